from hpc_sphdem.cli import main

raise SystemExit(main())
