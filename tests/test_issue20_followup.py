"""Issue 20 follow-up: a fresh-eyes trial of main (model-file key bounds, legs as a set, derived
names, an early Ctrl-C, the physics verdict's skipped criteria, wording)."""
import re
import time
from pathlib import Path

import pytest

from redkin import io
from redkin.io import ModelFileError, load_model

SHIPPED = Path(io.__file__).parent / "models"


def _with_source(tmp_path, line, name="m.toml"):
    text = (SHIPPED / "4-RRR.toml").read_text()
    assert re.search(r"(?m)^source = ", text)
    path = tmp_path / name
    path.write_text(re.sub(r'(?m)^source = .*$', lambda _: line, text, count=1))
    return path


@pytest.mark.parametrize("line", [
    'source = "Table 2 of https://x.org/paper.v1.2.3.4.5.6.7.8.pdf"',
    "source = 'Table 2 of https://x.org/paper.v1.2.3.4.5.6.7.8.pdf'",
    'source = """Table 2 of\nhttps://x.org/paper.v1.2.3.4.5.6.7.8.pdf\na.b.c.d.e.f.g.h.i = 1\n[a.b.c.d.e.f.g.h.i]"""',
    "source = '''Table 2 of\na.b.c.d.e.f.g.h.i.j = 1'''",
    'source = "x" # see a.b.c.d.e.f.g.h.i = 1',
    'source = "x"\n"a.b.c.d.e.f.g.h.i" = 1',
])
def test_dots_inside_strings_and_quoted_keys_are_not_key_parts(tmp_path, line):
    path = _with_source(tmp_path, line)
    if '"a.b.c.d.e.f.g.h.i" = 1' in line:  # a valid key, refused for its field, not its parts
        with pytest.raises(ModelFileError, match="unknown field"):
            load_model(path)
    else:
        assert load_model(path).m == 4


@pytest.mark.parametrize("line, shown", [
    ('source = "x"\na.b.c.d.e.f.g.h.i = 1', "a.b.c.d.e.f.g.h.i"),
    ('source = "x"\n[a.b."c.d".e.f.g.h.i.j]', 'a.b."c.d".e.f.g.h.i.j'),
    ('source = "x"\n[[a . b.c.d.e.f.g.h.i]]', "a . b.c.d.e.f.g.h.i"),
    ('source = "x"\nt = { x = 1, a.b.c.d.e.f.g.h.i = 2 }', "a.b.c.d.e.f.g.h.i"),
])
def test_nine_part_keys_and_headers_are_still_refused(tmp_path, line, shown):
    path = _with_source(tmp_path, line)
    n = (SHIPPED / "4-RRR.toml").read_text().split("\n").index(
        next(x for x in (SHIPPED / "4-RRR.toml").read_text().split("\n") if x.startswith("source = "))) + 2
    with pytest.raises(ModelFileError, match=rf"m.toml: line {n}: a dotted key of more than 8 parts \(.{{0,2}}{re.escape(shown.split(chr(34))[0])}"):
        load_model(path)


def test_the_key_scan_stays_linear_on_unclosed_strings():
    for text in ['"""\\"' * 200_000, "'" * 900_000, '"' * 900_000, "a." * 400_000]:
        t0 = time.perf_counter()
        try:
            io.check_text_bounds(text, "x.toml")
        except ModelFileError:
            pass
        assert time.perf_counter() - t0 < 1.0
