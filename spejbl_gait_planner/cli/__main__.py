"""``python -m spejbl_gait_planner.cli.main``: the same as ``spejbl-gait``."""

from spejbl_gait_planner.cli.main import main

raise SystemExit(main())
