# Which coefficients drive each energy and D_K? The article's study point (30 Hz, 200 N, a
# 5 kg tool, 300 s from rest) in z, with every coefficient of both ISO 10068:2012 models
# scaled by a uniform factor within +-20 %: 18 parameters, N = 1024 base samples, so
# N (2D + 2) = 38912 samples per model and 77824 cases. Run with
#     hte-sweep sensitivity configs/sensitivity.yaml
# then hte-sweep report results/sensitivity.zarr (the drivers and indices) and
# hte-sweep plot results/sensitivity.zarr --out figures (bar charts).
models: [iso10068_2012_model1, iso10068_2012_model2]
directions: [z]
frequency: 30        # Hz
amplitude: 200       # N
tool_mass: 5         # kg
duration: 300        # s
integrator: harmonic # the periodic steady state; rk4 integrates from rest (see README)
batch_size: 2048
sensitivity:
  samples: 1024
  seed: 1
  parameters:
    iso10068_2012_model1:z:m1: [0.8, 1.2]    # 1.2458 kg
    iso10068_2012_model1:z:m2: [0.8, 1.2]    # 0.0742 kg
    iso10068_2012_model1:z:k1: [0.8, 1.2]    # 1000 N/m
    iso10068_2012_model1:z:c1: [0.8, 1.2]    # 108.1 N s/m
    iso10068_2012_model1:z:k2: [0.8, 1.2]    # 50000 N/m
    iso10068_2012_model1:z:c2: [0.8, 1.2]    # 142.4 N s/m
    iso10068_2012_model2:z:m1: [0.8, 1.2]    # 1.1252 kg
    iso10068_2012_model2:z:m2: [0.8, 1.2]    # 0.0769 kg
    iso10068_2012_model2:z:m3: [0.8, 1.2]    # 0.02 kg
    iso10068_2012_model2:z:m4: [0.8, 1.2]    # 0.01 kg
    iso10068_2012_model2:z:k1: [0.8, 1.2]    # 1000 N/m
    iso10068_2012_model2:z:c1: [0.8, 1.2]    # 111.5 N s/m
    iso10068_2012_model2:z:k2: [0.8, 1.2]    # 12000 N/m
    iso10068_2012_model2:z:c2: [0.8, 1.2]    # 39.3 N s/m
    iso10068_2012_model2:z:k3: [0.8, 1.2]    # 43635 N/m
    iso10068_2012_model2:z:c3: [0.8, 1.2]    # 86.8 N s/m
    iso10068_2012_model2:z:k4: [0.8, 1.2]    # 174542 N/m
    iso10068_2012_model2:z:c4: [0.8, 1.2]    # 121 N s/m
  outputs: [energy_inertia, energy_dissipation, energy_elasticity, energy_all, input_energy,
            absorbed_power, dk_inertia, dk_dissipation, dk_elasticity, dk_all]
