"""Real glider data: readers (:mod:`.readers`), cleaning (:mod:`.clean`), windows (:mod:`.windows`),
ERDDAP fetching (:mod:`.erddap`), the corpus store (:mod:`.store`), quality filtering (:mod:`.quality`)
and the corpus the scenarios draw from (:mod:`.corpus`).

Import from the submodules: this package imports nothing itself, so ``rlpomcp --help`` stays fast.

Layer 5 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``); never a layer above.
"""
