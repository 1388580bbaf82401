# Scenario III (SPEC): closed discontinuity, silicone disk (x − 17)² + (y − 27)² ≤ 64, wood elsewhere.
name: III
shape: [30, 60, 1]
task: [M8, M10]
start: [17, 35, 0]
background: M10
regions:
  - material: M8
    sphere: {center: [17, 27, 0], radius: 8}
