from motionviewer.cli import main

raise SystemExit(main())
