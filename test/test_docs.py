"""The documentation as a reader sees it: the API page renders the docstrings' markup."""

from __future__ import annotations

import html
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_api_page_renders_the_docstrings_markup(tmp_path):
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html",
                           str(ROOT / "doc"), str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    page = (tmp_path / "api.html").read_text(encoding="utf-8")
    text = html.unescape(re.sub(r"<[^>]+>", "", page))
    for raw in ("``", ":meth:", ":func:", ":class:", "\\|"):
        assert raw not in text, raw  # markup shown as typed, or an escape left over
    assert page.count('class="docutils literal notranslate"') > 100  # ``key=value`` as code
    assert "<blockquote>" not in page  # an equation block run together into one paragraph
    # the friction law's block stays one line an equation, as written
    assert "g(v) = ((mu_s - mu_k) exp(-|v| / V_c) + mu_k) / K_s\n" in text
