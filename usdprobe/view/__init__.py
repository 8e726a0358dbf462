"""``usdprobe view``: one self-contained HTML page that shows a bake in any browser, offline.

`usdprobe.view.scene` gathers what the page shows from the stage (through ``source/``),
`usdprobe.view.decimate` fits big stages to the budget, `usdprobe.view.page` renders the
template (``page.html``, ``page.js``) with three.js from ``vendor/`` inlined. Importing this
package stays light (its names load on first use): the CLI reads the default budget from it
while building its parser.
"""

from .._exports import lazy

#: The points a page holds unless ``--budget`` (`ViewOptions.budget`) says otherwise.
DEFAULT_BUDGET = 1_000_000

_NAMES = {
    "gather_scene": "scene", "ViewOptions": "scene", "ViewScene": "scene",
    "render_page": "page", "cluster": "decimate",
}
__getattr__ = lazy(__name__, _NAMES)
__all__ = ["DEFAULT_BUDGET", *_NAMES]
