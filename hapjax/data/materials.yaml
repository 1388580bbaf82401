placeholder: true
materials:
- name: acrylic
  mu_E: 1.0
  sigma_E: 0.3
  mu_C: 10.0
  sigma_C: 0.5
- name: brick
  mu_E: 2.0
  sigma_E: 0.3
  mu_C: 9.0
  sigma_C: 0.5
- name: copper
  mu_E: 3.0
  sigma_E: 0.3
  mu_C: 8.0
  sigma_C: 0.5
- name: damp sponge
  mu_E: 4.0
  sigma_E: 0.3
  mu_C: 7.0
  sigma_C: 0.5
- name: feather
  mu_E: 5.0
  sigma_E: 0.3
  mu_C: 6.0
  sigma_C: 0.5
- name: rough foam
  mu_E: 6.0
  sigma_E: 0.3
  mu_C: 5.0
  sigma_C: 0.5
- name: plush toy
  mu_E: 7.0
  sigma_E: 0.3
  mu_C: 4.0
  sigma_C: 0.5
- name: silicone
  mu_E: 8.0
  sigma_E: 0.3
  mu_C: 3.0
  sigma_C: 0.5
- name: soft foam
  mu_E: 9.0
  sigma_E: 0.3
  mu_C: 2.0
  sigma_C: 0.5
- name: wood
  mu_E: 10.0
  sigma_E: 0.3
  mu_C: 1.0
  sigma_C: 0.5
