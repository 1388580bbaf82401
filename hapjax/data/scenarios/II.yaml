# Scenario II (SPEC): an arch whose slope inverts progressively,
# silicone where y < 31 + round(20·(1 − ((x − 14)/14)²)), wood elsewhere.
name: II
shape: [30, 60, 1]
task: [M8, M10]
start: [28, 31, 0]
background: M10
regions:
  - material: M8
    polynomial: {axis: y, of: x, base: 31, center: 14, scale: 14, coeffs: [20, 0, -20]}
