"""``python -m rlpomcp ...``: the ``rlpomcp`` command without the console script on ``PATH``.

Under ``ray job submit --runtime-env cluster/runtime_env.yaml -- python -m rlpomcp experiment NAME`` the
entrypoint runs in the job's copy of the working dir, where this package is importable although nothing put
``rlpomcp`` on the shell's ``PATH``.

Layer 16 of :data:`rlpomcp.layers.LAYERS` (the command line): may import any module of the package.
"""

import sys

from rlpomcp.cli import main

if __name__ == "__main__":
    sys.exit(main())
