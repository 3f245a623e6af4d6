from matrol.cli import main

raise SystemExit(main())
