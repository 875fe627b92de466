"""Named model descriptions. ``paper`` is the network of the paper's section 2.2.2.

Cell parameters are the paper's Table 1 (its ``I_bias = 2.2 mA`` is read as the
2.2 nA of the text). Probabilities are the text's: 25 % for excitatory and 75 %
for inhibitory projections. The weights between populations were in a figure
that is lost; the values here come from ``scpg calibrate`` (docs/model.md), whose
saved result is ``calibration/paper.json`` beside this file.
"""

from __future__ import annotations

import json
from importlib import resources

from scpg.errors import ConfigError
from scpg.model.network import CellType, Network, Population, Projection, Receptor
from scpg.model.parameters import LIFParameters

E, I = Receptor.EXCITATORY, Receptor.INHIBITORY
P_EXC, P_INH = 0.25, 0.75        # section 2.2.2
W_SELF_EXC, W_SELF_INH = 4.0, 1.5  # nA, section 2.2.2
I_ST = 2.2                        # nA, section 2.2.2 and 3.1.1
N_CPG, N_REF = 100, 50            # section 3.1 and 2.2.2

#: Weights (nA) and other choices not given by the text: the values of ``calibration/paper.json``
#: (``scpg calibrate``), repeated here so the description reads without the file.
PAPER_FREE_PARAMETERS = {
    "w_cross": 0.375,  # A<->B and P1<->P2 inhibition (75 %)
    "w_a_1": 6.5011,  # A -> P1 excitatory (25 %)
    "w_b_2": 0.5921,  # B -> P2 inhibitory (75 %)
    "w_ref_1": 2.6829,  # Ref -> P1 inhibitory (75 %)
    "w_ref_2": 0.1551,  # Ref -> P2 excitatory (25 %)
    "w_1_ab": 1.5323,  # P1 -> A, B inhibitory (75 %)
    "w_2_ab": 0.0094,  # P2 -> A, B excitatory (25 %)
    "delay": 1.0,  # ms, all projections (not calibrated)
    "tau_refrac": 1.0,  # ms
}


def calibrated_parameters() -> dict[str, float]:
    """The free parameters of the ``paper`` preset: the saved calibration result if present."""
    params = dict(PAPER_FREE_PARAMETERS)
    try:
        text = resources.files("scpg.model").joinpath("calibration/paper.json").read_text()
    except (FileNotFoundError, ModuleNotFoundError):
        return params
    saved = json.loads(text)["parameters"]
    unknown = set(saved) - set(params)
    if unknown:
        raise ConfigError(f"calibration/paper.json: unknown parameter {sorted(unknown)[0]!r}")
    params.update(saved)
    return params


def paper_network(n: int = N_CPG, n_ref: int = N_REF, i_st: float = I_ST, **free: float) -> Network:
    """The full sCPG of the paper (populations A, B, 1, 2 of ``n`` cells, Ref of ``n_ref``).

    ``free`` overrides entries of :data:`PAPER_FREE_PARAMETERS` (weights in nA, delay and
    tau_refrac in ms).
    """
    p = calibrated_parameters()
    unknown = set(free) - set(p)
    if unknown:
        raise ConfigError(f"{sorted(unknown)[0]} is not a free parameter; allowed: {', '.join(sorted(p))}")
    p.update(free)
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

    def pair(x, y):
        """Self-excitation, self-inhibition and cross-inhibition of a half-centre pair."""
        return [
            Projection(x, x, P_EXC, W_SELF_EXC, E, d), Projection(x, x, P_INH, W_SELF_INH, I, d),
            Projection(y, y, P_EXC, W_SELF_EXC, E, d), Projection(y, y, P_INH, W_SELF_INH, I, d),
            Projection(x, y, P_INH, p["w_cross"], I, d), Projection(y, x, P_INH, p["w_cross"], I, d),
        ]

    projs = pair("A", "B") + pair("P1", "P2") + [
        Projection("A", "P1", P_EXC, p["w_a_1"], E, d),
        Projection("B", "P2", P_INH, p["w_b_2"], I, d),
        Projection("Ref", "P1", P_INH, p["w_ref_1"], I, d),
        Projection("Ref", "P2", P_EXC, p["w_ref_2"], E, d),
        Projection("P1", "A", P_INH, p["w_1_ab"], I, d),
        Projection("P1", "B", P_INH, p["w_1_ab"], I, d),
        Projection("P2", "A", P_EXC, p["w_2_ab"], E, d),
        Projection("P2", "B", P_EXC, p["w_2_ab"], E, d),
    ]
    return Network(pops, tuple(projs), dt=1.0, sensor_population="Ref", name="paper")


def cpg_ab_network(n: int = N_CPG, i_st: float = I_ST, **free: float) -> Network:
    """CPG_AB alone (section 3.1.1): populations A and B with their own projections."""
    return paper_network(n=n, i_st=i_st, **free).isolated(("A", "B"))


PRESETS = {"paper": paper_network, "cpg-ab": cpg_ab_network}


def preset(name: str, **kwargs) -> Network:
    if name not in PRESETS:
        raise ConfigError(f"preset = {name!r} is unknown; allowed: {', '.join(map(repr, PRESETS))}")
    return PRESETS[name](**kwargs)
