"""Write the generated tables into the docs: every node's topics and parameters, from the code.

Run ``scripts/run.sh python scripts/generate_docs.py`` after changing a topic (``interface.py``)
or a setting (its field's ``setting(...)``); ``test/test_docs.py`` fails until the docs agree.
A block is the text between ``<!-- generated: NAME -->`` and ``<!-- end generated -->``.
"""

from pathlib import Path
import re
import sys

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from duaxel_control.interface import (CONTROLLER_TOPICS, FOLLOWER_TOPICS, SIM_TOPICS,  # noqa: E402
                                      topic_table)
from duaxel_control.parameters import CONTROLLER, FOLLOWER  # noqa: E402
from duaxel_control.sim.sim_settings import SIM  # noqa: E402

#: ``{block name: (docs file, generated text)}``.
BLOCKS = {
    'duaxel_controller topics': ('docs/controller.md', topic_table(CONTROLLER_TOPICS)),
    'duaxel_controller parameters': ('docs/controller.md', CONTROLLER.markdown_table()),
    'duaxel_path_follower topics': ('docs/odometry.md', topic_table(FOLLOWER_TOPICS)),
    'duaxel_path_follower parameters': ('docs/odometry.md', FOLLOWER.markdown_table()),
    'duaxel_sim topics': ('docs/plant.md', topic_table(SIM_TOPICS)),
    'duaxel_sim parameters': ('docs/plant.md', SIM.markdown_table()),
}


def block_pattern(name):
    """The regular expression of block ``name`` (its markers included)."""
    return re.compile(rf'(<!-- generated: {re.escape(name)} -->\n).*?(\n<!-- end generated -->)',
                      re.DOTALL)


def main():
    """Rewrite every block; print what changed; exit 1 if a block's markers are missing."""
    missing = []
    for name, (path, text) in BLOCKS.items():
        file = ROOT / path
        content = file.read_text(encoding='utf-8')
        pattern = block_pattern(name)
        if not pattern.search(content):
            missing.append(f'{path}: no <!-- generated: {name} --> block')
            continue
        updated = pattern.sub(lambda m: m.group(1) + text + m.group(2), content)
        if updated != content:
            file.write_text(updated, encoding='utf-8')
            print(f'{path}: {name} updated')
    for line in missing:
        print(line, file=sys.stderr)
    return 1 if missing else 0


if __name__ == '__main__':
    sys.exit(main())
