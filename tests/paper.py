"""Published values of Shen, Wu & Yu (1996), as printed in the paper (the known answers)."""

from relayid.plant import Plant

EXAMPLES = {
    # Example 1, Wood-Berry x_D-R loop: 12.8 e^{-s}/(16.8 s + 1), h = 1, delta_i = 0.1
    "ex1": {
        "plant": Plant.fopdt(12.8, 16.8, 1.0),
        "delta_i": 0.1,
        "published": {
            "a": 0.7397,
            "delta_a": 0.0942,
            "Kp_df": 18.87,
            "Kp": 12.79,
            "Ku": 1.72,
            "wu": 1.616,
        },
    },
    # Example 3: e^{-2s}/(10 s + 1), h = 1, delta_i = 0.05
    "ex3": {
        "plant": Plant.fopdt(1.0, 10.0, 2.0),
        "delta_i": 0.05,
        "published": {"Kp": 0.999, "Ku": 7.023, "wu": 0.855},
        "fopdt": {"tau": 8.118, "D": 2.005},
        "sopdt": {"tau1": 8.118},
    },
    # Example 4: e^{-2s}/((10 s + 1)(s + 1)), h = 1, delta_i = 0.05
    "ex4": {
        "plant": Plant.sopdt(1.0, 10.0, 1.0, 2.0),
        "delta_i": 0.05,
        "published": {"Kp": 0.998, "Ku": 6.553, "wu": 0.597},
        "sopdt": {"tau1": 9.14, "tau2": 1.044},
        "fopdt": {"tau": 10.82},
    },
}
