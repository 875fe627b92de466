"""Named model descriptions. ``paper`` is the network of the paper's section 2.2.2.

Cell parameters are the paper's Table 1 (its ``I_bias = 2.2 mA`` is read as the
2.2 nA of the text). Probabilities are the text's: 25 % for excitatory and 75 %
for inhibitory projections. The weights between populations were in a figure
that is lost; the values here come from ``scpg calibrate`` (docs/model.md), whose
saved result is ``calibration/paper.json`` beside this file.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from functools import lru_cache, partial
from importlib import resources

from scpg.errors import ConfigError, check_choice
from scpg.model.network import CellType, Network, Population, Projection, Receptor
from scpg.model.parameters import LIFParameters

E, I = Receptor.EXCITATORY, Receptor.INHIBITORY
P_EXC, P_INH = 0.25, 0.75        # section 2.2.2
W_SELF_EXC, W_SELF_INH = 4.0, 1.5  # nA, section 2.2.2
I_ST = 2.2                        # nA, section 2.2.2 and 3.1.1
N_CPG, N_REF = 100, 50            # section 3.1 and 2.2.2

#: The free parameters (weights in nA, delay and tau_refrac in ms) that the text does not give.
#: The ``paper`` preset's values are those of ``calibration/paper.json`` (``scpg calibrate``),
#: repeated here so that the description reads without the file (a test keeps them in step).
PAPER_FREE_PARAMETERS = {
    "w_cross": 0.8099,  # A<->B inhibition (75 %)
    "w_12": 2.4564,  # P1<->P2 inhibition (75 %); records before this one (paper-v3 and older) tie it to w_cross
    "w_a_1": 180.6622,  # A -> P1 excitatory (25 %)
    "w_b_2": 97.9383,  # B -> P2 inhibitory (75 %)
    "w_ref_1": 17.7201,  # Ref -> P1 inhibitory (75 %)
    "w_ref_2": 3.7666,  # Ref -> P2 excitatory (25 %)
    "w_1_a": 36.2703,  # P1 -> A inhibitory (75 %)
    "w_1_b": 8.9682,  # P1 -> B inhibitory (75 %)
    "w_2_a": 0.0112,  # P2 -> A excitatory (25 %)
    "w_2_b": 0.0103,  # P2 -> B excitatory (25 %)
    "delay": 1.0,  # ms, all projections
    "tau_refrac": 5.0,  # ms
}

#: Parameter names of earlier calibration files, and the names they stand for now.
_ALIASES = {"w_1_ab": ("w_1_a", "w_1_b"), "w_2_ab": ("w_2_a", "w_2_b")}

#: Calibrated presets: preset name -> file in ``calibration/``, kept so that results made with each
#: stay reproducible. ``paper-v1`` is the first calibration (tied P1->A,B and P2->A,B; tau_refrac in
#: {1, 2} ms); ``paper-v2`` the robust one, scored on the sweep's two ends (its sweep has plateaus);
#: ``paper-v3`` the graded one, scored on the shape of the whole sweep; ``paper`` the one robust to the
#: hardware, scored on the emulations too, with P1<->P2 untied from A<->B (docs/model.md).
CALIBRATIONS = {"paper": "paper.json", "paper-v3": "paper-v3.json", "paper-v2": "paper-v2.json",
                "paper-v1": "paper-v1.json"}


def _expand_aliases(params: dict, where: str) -> dict:
    out = {}
    for key, value in params.items():
        for name in _ALIASES.get(key, (key,)):
            out[name] = value
    unknown = set(out) - set(PAPER_FREE_PARAMETERS)
    if unknown:
        raise ConfigError(f"{where}: {sorted(unknown)[0]} is not a free parameter; allowed: "
                          f"{', '.join(sorted(PAPER_FREE_PARAMETERS))}")
    return out


def calibrated_parameters(calibration: str = "paper") -> dict[str, float]:
    """The free parameters of a calibrated preset (``paper``, ``paper-v2``, ``paper-v1``), from its saved file."""
    check_choice("calibration", calibration, list(CALIBRATIONS))
    return dict(_saved_parameters(calibration))


@lru_cache(maxsize=None)
def _saved_parameters(calibration: str) -> tuple[tuple[str, float], ...]:
    """The saved file's parameters over :data:`PAPER_FREE_PARAMETERS`, read once per process (the record is large)."""
    params = dict(PAPER_FREE_PARAMETERS)
    try:
        text = resources.files("scpg.model").joinpath("calibration", CALIBRATIONS[calibration]).read_text()
    except (FileNotFoundError, ModuleNotFoundError):
        if calibration != "paper":
            raise ConfigError(f"calibration/{CALIBRATIONS[calibration]} is missing") from None
        return tuple(params.items())
    saved = _expand_aliases(json.loads(text)["parameters"], f"calibration/{CALIBRATIONS[calibration]}")
    params.update(saved)
    if "w_12" not in saved:       # records before paper-v4 had one cross-inhibition weight for both pairs
        params["w_12"] = params["w_cross"]
    return tuple(params.items())


def paper_network(n: int = N_CPG, n_ref: int = N_REF, i_st: float = I_ST, calibration: str = "paper",
                  **free: float) -> Network:
    """The full sCPG of the paper (populations A, B, 1, 2 of ``n`` cells, Ref of ``n_ref``).

    ``calibration`` picks the saved free parameters (``paper``, or the earlier ``paper-v3``, ``paper-v2``,
    ``paper-v1``); ``free`` overrides entries of :data:`PAPER_FREE_PARAMETERS` (weights in nA, delay and
    tau_refrac in ms; ``w_1_ab`` / ``w_2_ab`` set both P1->A,B / P2->A,B weights; ``w_cross`` is A<->B
    alone, ``w_12`` P1<->P2).
    """
    p = calibrated_parameters(calibration)
    p.update(_expand_aliases(free, "paper_network"))
    cell = LIFParameters(tau_refrac=p["tau_refrac"])
    driven = LIFParameters(tau_refrac=p["tau_refrac"], i_offset=i_st)
    pops = (
        Population("A", n, CellType.IF_CURR_EXP, driven),
        Population("B", n, CellType.IF_CURR_EXP, driven),
        Population("P1", n, CellType.IF_CURR_EXP, cell),
        Population("P2", n, CellType.IF_CURR_EXP, cell),
        Population("Ref", n_ref, CellType.SPIKE_SOURCE_POISSON),
    )
    d = p["delay"]

    def pair(x, y, w_cross):
        """Self-excitation, self-inhibition and cross-inhibition of a half-centre pair."""
        return [
            Projection(x, x, P_EXC, W_SELF_EXC, E, d), Projection(x, x, P_INH, W_SELF_INH, I, d),
            Projection(y, y, P_EXC, W_SELF_EXC, E, d), Projection(y, y, P_INH, W_SELF_INH, I, d),
            Projection(x, y, P_INH, w_cross, I, d), Projection(y, x, P_INH, w_cross, I, d),
        ]

    projs = pair("A", "B", p["w_cross"]) + pair("P1", "P2", p["w_12"]) + [
        Projection("A", "P1", P_EXC, p["w_a_1"], E, d),
        Projection("B", "P2", P_INH, p["w_b_2"], I, d),
        Projection("Ref", "P1", P_INH, p["w_ref_1"], I, d),
        Projection("Ref", "P2", P_EXC, p["w_ref_2"], E, d),
        Projection("P1", "A", P_INH, p["w_1_a"], I, d),
        Projection("P1", "B", P_INH, p["w_1_b"], I, d),
        Projection("P2", "A", P_EXC, p["w_2_a"], E, d),
        Projection("P2", "B", P_EXC, p["w_2_b"], E, d),
    ]
    return Network(pops, tuple(projs), dt=1.0, sensor_population="Ref",
                   name="paper" if calibration == "paper" else calibration)


def cpg_ab_network(n: int = N_CPG, i_st: float = I_ST, calibration: str = "paper", **free: float) -> Network:
    """CPG_AB alone (section 3.1.1): populations A and B with their own projections."""
    return paper_network(n=n, n_ref=N_REF, i_st=i_st, calibration=calibration, **free).isolated(("A", "B"))


PRESETS: dict[str, Callable[..., Network]] = {
    "paper": paper_network,
    "cpg-ab": cpg_ab_network,
    "paper-v3": partial(paper_network, calibration="paper-v3"),
    "cpg-ab-v3": partial(cpg_ab_network, calibration="paper-v3"),
    "paper-v2": partial(paper_network, calibration="paper-v2"),
    "cpg-ab-v2": partial(cpg_ab_network, calibration="paper-v2"),
    "paper-v1": partial(paper_network, calibration="paper-v1"),
    "cpg-ab-v1": partial(cpg_ab_network, calibration="paper-v1"),
}


def preset(name: str, **kwargs) -> Network:
    if name not in PRESETS:
        raise ConfigError(f"preset = {name!r} is unknown; allowed: {', '.join(map(repr, PRESETS))}")
    return PRESETS[name](**kwargs)
