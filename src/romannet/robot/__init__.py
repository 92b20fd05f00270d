"""The real robot, beside the simulation: a UR arm (``ur_rtde``) with a suction cup or a Robotiq-style gripper, a
RealSense camera above the workspace, its calibration, a safety envelope, and a bench that the environments, the
learners and the evaluation drive as they drive the simulated workbench (see :mod:`romannet.sim.bench`).

- :mod:`~romannet.robot.config`: ``robot.toml``, the robot's configuration.
- :mod:`~romannet.robot.arm`: the arm commands every arm backend executes (top-down linear moves, grip, release,
  holding), and :mod:`~romannet.robot.safety`: the envelope every target is checked against before it is sent.
- :mod:`~romannet.robot.ur` (with :mod:`~romannet.robot.robotiq`): the UR backend; :mod:`~romannet.robot.simulated`:
  the simulated arm and camera, executing the same commands in the PyBullet workbench.
- :mod:`~romannet.robot.camera`: frames and their height maps; :mod:`~romannet.robot.realsense` and
  :mod:`~romannet.robot.session` (recorded sessions): the camera backends.
- :mod:`~romannet.robot.calibration`: the camera's pose in the base frame from a marker on the tool.
- :mod:`~romannet.robot.bench`: the paper's primitives on a camera and an arm.

The layers above use it from their own modules: :mod:`romannet.learning.robot_training` (the Trainer on a robot's
bench) and :mod:`romannet.robot_commands` (``romannet robot ...``, at the command line's level).

The heavy optional libraries (``pyrealsense2``, ``ur_rtde``, OpenCV) are imported inside the backends that use them:
``pip install 'romannet[robot]'``.
"""
