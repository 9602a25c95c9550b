import sys

from tauhil.cli import main

sys.exit(main())
