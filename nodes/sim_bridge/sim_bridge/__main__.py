"""python -m sim_bridge --ros-args -r __node:=sim_bridge --params-file F.yaml"""
import sys

from .node import main

sys.exit(main())
