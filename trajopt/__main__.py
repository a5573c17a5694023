from trajopt.cli import main

raise SystemExit(main())
