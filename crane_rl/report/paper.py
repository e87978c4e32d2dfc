"""The paper's numbers and experiment cells, in one place (*Deep Deterministic Policy Gradient with
Constraints for Gait Optimisation of Biped Robots*): what the reproduction, the claim verdicts, the
notebooks and the trainers compare with or run on.
"""

from __future__ import annotations

#: Fig. 7: how many times faster CDDPG converges than DDPG, per training state 1–4.
PAPER_RATIOS = {1: 1.5, 2: 2.5, 3: 2.0, 4: 2.0}

#: Table 3 (stairs): riser heights [m]; Table 4 (uniform stones): spacings [m] (0.23 m is ours: the
#: spacing where the legacy walker's footholds failed, kept as a fourth cell).
STAIR_HEIGHTS_M = (0.01, 0.02, 0.03)
STONE_SPACINGS_M = (0.2, 0.23, 0.3, 0.4)
#: Fig. 15–16 (non-uniform stones): the seeded layouts we run.
RANDOM_STONE_SEEDS = tuple(range(7))

#: Tables 3 / 4: the paper's SAME (sum over joints of |ME|; unit not stated, read as degrees).
PAPER_SAME = {
    "stairs": {
        "hf": {0.01: 0.4412, 0.02: 0.8496, 0.03: 0.9078},
        "hfcddpg": {0.01: 0.3580, 0.02: 0.6943, 0.03: 0.6751},
    },
    "stones": {
        "hf": {0.2: 0.2393, 0.3: 0.3838, 0.4: 0.4438},
        "hfcddpg": {0.2: 0.1514, 0.3: 0.1645, 0.4: 0.2681},
    },
}
#: Tables 3 / 4: the paper's per-joint ME ± SD (unit not stated: read as degrees, see
#: :func:`crane_rl.report.sections.paper_joint_table`), terrain -> controller -> parameter -> joint
#: -> (ME, SD).
PAPER_JOINT_ERRORS = {
    "stairs": {
        "hf": {
            0.01: {
                "q1": (-0.0865, 0.1362),
                "q2": (0.1342, 0.1604),
                "q3": (0.0081, 0.2750),
                "q4": (0.2124, 0.2492),
            },
            0.02: {
                "q1": (-0.0973, 0.1405),
                "q2": (0.1200, 0.1662),
                "q3": (0.1580, 0.2853),
                "q4": (0.4743, 0.2538),
            },
            0.03: {
                "q1": (-0.1121, 0.1521),
                "q2": (-0.2403, 0.1855),
                "q3": (0.2589, 0.2967),
                "q4": (0.2965, 0.2598),
            },
        },
        "hfcddpg": {
            0.01: {
                "q1": (-0.0775, 0.1148),
                "q2": (-0.1280, 0.1449),
                "q3": (-0.0017, 0.2083),
                "q4": (0.1508, 0.2328),
            },
            0.02: {
                "q1": (-0.0910, 0.1006),
                "q2": (0.0899, 0.1526),
                "q3": (0.1072, 0.2112),
                "q4": (0.4062, 0.2371),
            },
            0.03: {
                "q1": (-0.1008, 0.1348),
                "q2": (-0.1730, 0.1692),
                "q3": (0.1161, 0.2238),
                "q4": (0.2852, 0.2531),
            },
        },
    },
    "stones": {
        "hf": {
            0.2: {
                "q1": (-0.0780, 0.0879),
                "q2": (-0.0036, 0.0160),
                "q3": (-0.0814, 0.2180),
                "q4": (0.0763, 0.1742),
            },
            0.3: {
                "q1": (-0.1328, 0.1532),
                "q2": (-0.0060, 0.0262),
                "q3": (-0.1848, 0.3069),
                "q4": (0.0602, 0.1738),
            },
            0.4: {
                "q1": (-0.1558, 0.1818),
                "q2": (-0.0069, 0.0304),
                "q3": (-0.2287, 0.3434),
                "q4": (0.0524, 0.1843),
            },
        },
        "hfcddpg": {
            0.2: {
                "q1": (-0.0641, 0.0662),
                "q2": (-0.0029, 0.0103),
                "q3": (0.0189, 0.1419),
                "q4": (0.0655, 0.2036),
            },
            0.3: {
                "q1": (-0.0967, 0.1031),
                "q2": (-0.0043, 0.0134),
                "q3": (-0.0248, 0.1960),
                "q4": (0.0387, 0.1910),
            },
            0.4: {
                "q1": (-0.1397, 0.1648),
                "q2": (-0.0055, 0.0172),
                "q3": (-0.1156, 0.3381),
                "q4": (0.0073, 0.1812),
            },
        },
    },
}
#: The paper's figures that the reproduction redraws, by number: their captions (as printed) and, for
#: Fig. 8 and 9 and Fig. 10, what the text says they show.
PAPER_FIGURES = {
    3: "Joint angular velocities under the direct inverse kinematics method",
    4: "Joint angular velocities under constrained damped least square method",
    5: "The target joint angle without constraints",
    6: "The target joint angle with constraints",
    7: "Rewards for different states",
    8: "Training curve of different states under conventional constraints (the text: the state transitions)",
    9: "Training curve of different states with constrained layer (the text: the state transitions)",
    10: "Uniform discrete terrain walking (so captioned; the text cites it for the stairs experiment)",
    11: "Foot placement up and down stairs with HF",
    12: "Foot placement up and down stairs with HFCDDPG",
    13: "Uniform discrete terrain walking",
    14: "The foot placement of uniform discrete terrain",
    15: "Non-uniform discrete terrain walking",
    16: "The foot placement of non-uniform discrete terrain",
}

#: Controllers of Tables 3 and 4: HF, HF + the paper's offline corrector, HF + the closed-loop residual.
TABLE_CONTROLLERS = ("hf", "hfcddpg", "hfcddpg-cl")
