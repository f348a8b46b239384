"""`python -m scooplab ...` is the `scooplab` command (the rig plant starts `python -m scooplab hw emulate`)."""

from scooplab.cli import main

main()
