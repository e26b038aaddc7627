"""The generated net, checked from the net file with sumolib (an independent parser)."""

from collections import Counter

import pytest

from harl_aim.scenario.network import APPROACHES

pytestmark = pytest.mark.sumo  # netconvert builds the net, sumolib reads it


@pytest.fixture(scope="module")
def net(default_scenario):
    import sumolib  # here, not at the top: the module is collected without SUMO too

    return sumolib.net.readNet(str(default_scenario.net.path), withInternal=True)


def test_four_approaches_of_two_incoming_and_two_outgoing_lanes(net):
    for name, _ in APPROACHES:
        assert net.getEdge(f"{name}2C").getLaneNumber() == 2
        assert net.getEdge(f"C2{name}").getLaneNumber() == 2
        assert net.getEdge(f"{name}2C").getSpeed() == pytest.approx(15.0)
        assert net.getEdge(f"{name}2C").getLength() == pytest.approx(250.0, abs=0.01)


def _through(junction):
    return [c for c in junction.getConnections() if c.getFrom().getFunction() != "internal"]


def test_exactly_sixteen_movements_with_the_papers_lane_rules(net):
    junction = net.getNode("C")
    assert junction.getType() == "priority"  # never 'unregulated': collisions register
    seen = Counter()
    for conn in _through(junction):
        lane = conn.getFromLane().getIndex()
        seen[(conn.getFrom().getID(), lane, conn.getDirection())] += 1
    assert sum(seen.values()) == 16
    for name, _ in APPROACHES:
        edge = f"{name}2C"
        # right lane: straight and right; left lane: straight and left
        assert seen[(edge, 0, "s")] == 1 and seen[(edge, 0, "r")] == 1
        assert seen[(edge, 1, "s")] == 1 and seen[(edge, 1, "l")] == 1


def test_our_parser_finds_the_same_movements(default_scenario, net):
    ours = {(m.from_lane, m.to_lane, m.direction) for m in default_scenario.net.movements}
    theirs = {(c.getFromLane().getID(), c.getToLane().getID(), c.getDirection())
              for c in _through(net.getNode("C"))}
    assert ours == theirs
    for m in default_scenario.net.movements:
        lengths = sum(net.getLane(lane).getLength() for lane in m.internal_lanes)
        assert m.path_length == pytest.approx(lengths)


def test_junction_speeds_are_each_paths_lowest_limit_through_the_junction(default_scenario):
    """Straight on at the roads' limit; turns slower, the tighter right turn slowest (the go-now
    claims of the reservation table end at these)."""
    net = default_scenario.net
    by_turn = {d: {round(float(v), 2) for m, v in zip(net.movements, net.junction_speeds)
                   if m.direction == d} for d in "slr"}
    assert by_turn["s"] == {15.0}
    assert len(by_turn["l"]) == 1 and len(by_turn["r"]) == 1
    assert by_turn["r"].pop() < by_turn["l"].pop() < 15.0
