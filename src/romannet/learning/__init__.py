"""Learning PAC-RoManNet: the agent's decision cycle (agent.py), the learning step (step.py), the rewards
(eq. 2-6), the robust loss, exploration (eq. 7-9) and replay, the trainers by trial and error (trainer.py, actors.py)
and from demonstrations (demos.py, imitation.py), and their checkpoints.

The maths modules (rewards, robust_loss, exploration, replay) work on numpy arrays and torch tensors alone; the
agent, the learning step and the trainers drive the networks (``romannet.models``) on the environments
(``romannet.envs``).
"""
