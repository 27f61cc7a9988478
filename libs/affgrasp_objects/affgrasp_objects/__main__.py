import sys

from affgrasp_objects import main

sys.exit(main())
