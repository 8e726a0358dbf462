"""``usdprobe view``: one self-contained HTML page that shows a bake in any browser, offline.

`usdprobe.view.scene` gathers what the page shows from the stage (through ``source/``),
`usdprobe.view.decimate` fits big stages to the budget, `usdprobe.view.page` renders the
template (``page.html``, ``page.js``) with three.js from ``vendor/`` inlined. This module
stays light: the CLI reads the default budget from it while building its parser.
"""

DEFAULT_BUDGET = 1_000_000  # points a page holds unless --budget says otherwise
