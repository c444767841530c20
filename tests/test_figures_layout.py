"""The figures are laid out once: after ``figures._tight_layout`` a figure has no layout engine,
so savefig draws it once, and its PNG is the one tight_layout's placeholder engine gave (which
savefig drew twice)."""

from __future__ import annotations

import json

import pytest

from experiments import figures


def test_a_laid_out_figure_keeps_no_layout_engine():
    plt = figures._pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0], label="a line")
    ax.legend()
    figures._tight_layout(fig, rect=(0, 0.1, 1, 0.95))
    assert fig.get_layout_engine() is None
    plt.close(fig)


def test_every_figure_is_the_same_png_as_with_the_placeholder_engine(smoke_reproduction,
                                                                     tmp_path, monkeypatch):
    out, _ = smoke_reproduction
    data = json.loads((out / "results.json").read_text())
    (tmp_path / "once").mkdir()
    (tmp_path / "twice").mkdir()
    once = figures.write_figures(data, tmp_path / "once")
    monkeypatch.setattr(figures, "_tight_layout", lambda fig, **kw: fig.tight_layout(**kw))
    twice = figures.write_figures(data, tmp_path / "twice")
    assert once == twice and len(once) == len(list((tmp_path / "once").glob("*.png")))
    for name in once:
        assert (tmp_path / "once" / name).read_bytes() == (tmp_path / "twice" / name
                                                            ).read_bytes(), name
        assert (tmp_path / "once" / name).read_bytes() == (out / name).read_bytes(), name


@pytest.fixture(autouse=True)
def _closed_figures():
    yield
    figures._pyplot().close("all")
