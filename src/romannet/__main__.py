from romannet.cli import main

raise SystemExit(main())
