"""pybullet multibody beyond one multibody's link cap: a deep tree is cut into pieces
with floating bases (a particle each), joined by closing rods where it was cut."""

from __future__ import annotations

import numpy as np
import pytest

import verlet
from reference import pybullet_engine
from reference.pybullet_engine import MAX_LINKS, PybulletEngine
from reference.topology import skeleton_of
from tests.reference.helpers import chain10

ENGINE_TYPE = PybulletEngine  # the module's `engine` fixture (conftest)


@pytest.mark.parametrize(("links", "pieces"), [(122, [1, 120]), (300, [59, 119, 120])])
def test_a_deep_chain_is_cut_into_pieces_under_the_cap(links, pieces):
    model = verlet.chain([0.2] * links, 1 / links, 1 / links)
    skeleton = skeleton_of(model, MAX_LINKS)
    assert [len(t.order) for t in skeleton.trees] == pieces
    assert skeleton.floating == (False, *[True] * (len(pieces) - 1))
    # every moving particle is in one piece, as a link or a floating root
    assert sorted(skeleton.moving.tolist()) == list(range(1, links + 1))
    # each cut left its constraint to a closing rod; with it every piece keeps the cap
    assert len(skeleton.closing) == len(pieces) - 1
    assert max(pybullet_engine.tree_links(skeleton)) <= MAX_LINKS


def test_cut_chain_follows_the_whole_one(engine, monkeypatch):
    model = chain10(np.radians(60))
    whole = [engine.simulate(model, 1 / 240, 120, substeps=k) for k in (1, 4)]
    monkeypatch.setattr(pybullet_engine, "link_cap", lambda _model: 4)
    cut = [engine.simulate(model, 1 / 240, 120, substeps=k) for k in (1, 4)]
    assert (cut[0].settings["multibodies"], cut[0].settings["closing_rods"]) == (3, 2)
    diff = [np.abs(c.positions - w.positions).max() for c, w in zip(cut, whole, strict=True)]
    # the seams' point-to-point gives a little while the chain swings: measured 3.15e-3 m
    # over 0.5 s at 1/240 s, 7.5e-4 with 4 substeps (first order, 4.2x); bound 2x
    assert diff[0] < 6e-3
    assert diff[1] < diff[0] / 3


def test_a_chain_past_the_cap_runs_as_the_whole_one_would(engine):
    model = verlet.chain([np.radians(10)] * 122, 1 / 122, 1 / 122)
    tr = engine.simulate(model, 1 / 240, 240, substeps=4)
    assert tr.settings["multibodies"] == 2
    # measured on the seam: strain 4.55e-5 over 1 s (the links are exact); bound 2x
    assert model.strain(tr.positions).max() < 1e-4
    e = model.energy(tr.positions, tr.velocities)
    # the uncut 121-link chain drifts 1.8e-4 J in energy here; the cut 122 1.76e-4; 2x
    assert np.abs(e - e[0]).max() < 4e-4
    # a floating base starts where its particle is, moving as it moves (rounding only)
    spinning = verlet.chain([0.2] * 122, 1 / 122, 1 / 122, angular_velocities=[0.5] * 122)
    start = engine.simulate(spinning, 1 / 240, 0).info
    assert start["initial_position_error"] < 1e-12
    assert start["initial_velocity_error"] < 1e-12
