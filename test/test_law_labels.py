"""Every law is known to the analysis summary and the figures (issue 11): the summary shows a
law's declared parameters from the registry (a plug-in not installed here: the values the bag
stored), and every label gets a colour of its own in a figure."""
from mr_halfcar_ros.control import registry
from mr_halfcar_ros.offline.analyze.summary import law_text
from mr_halfcar_ros.offline.plots import CONTROLLER_COLORS, colors_for, controller_name
from mr_halfcar_ros.params import load_controller_params


def test_summary_shows_each_laws_declared_parameters():
    for name, cls in registry.COMPARISON.items():
        cp = load_controller_params(overrides={"algorithm": name})
        shown = law_text(cp)
        assert [s.split(" = ")[0] for s in shown] == [f"{name}.{q.name}" for q in cls.parameters]
        assert shown == [f"{name}.{q.name} = {q.default:g}" if isinstance(q.default, float)
                         else f"{name}.{q.name} = {q.default}" for q in cls.parameters]
    cp = load_controller_params(overrides={"algorithm": "hybrid", "hybrid.alpha": 0.4})
    assert "hybrid.alpha = 0.4" in law_text(cp)
    assert law_text(load_controller_params(overrides={"algorithm": "skyhook"})) == []


def test_a_plug_in_not_installed_here_shows_what_the_bag_stored():
    cp = load_controller_params(overrides={"algorithm": "nowhere_xyz:Law", "law.gain": 3.0})
    assert law_text(cp) == ["law.gain = 3.0"]


def test_every_label_of_a_figure_has_its_own_colour():
    labels = ["passive_0A", *registry.BUILTINS, "passive_0.5A", "mymod:Law", "example_law",
              *(f"plug{k}" for k in range(15))]
    colors = colors_for(labels)
    assert set(colors) == set(labels)
    for c in registry.BUILTINS:                       # the built-ins keep theirs
        if c in CONTROLLER_COLORS:
            assert colors[c] == CONTROLLER_COLORS[c]
    assert all(c in CONTROLLER_COLORS for c in registry.COMPARISON)
    few = labels[:len(registry.BUILTINS) + 6]         # within the palette: all distinct
    assert len(set(colors_for(few).values())) == len(set(few))
    assert colors_for(["b", "a"]) == colors_for(["b", "a"])    # the same figure, the same colours
    assert controller_name("passive_0.5A") == "passive 0.5 A"
    assert controller_name("hybrid") == "hybrid Skyhook-Groundhook"
    assert controller_name("mymod:Law") == "mymod:Law"
