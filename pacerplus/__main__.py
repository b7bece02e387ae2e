from pacerplus.pipeline.cli import main

raise SystemExit(main())
