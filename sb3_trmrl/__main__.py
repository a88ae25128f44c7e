"""``python -m sb3_trmrl``: see :mod:`sb3_trmrl.cli`."""

from sb3_trmrl.cli import main

main()
