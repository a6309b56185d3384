cem:
  population: 20
  rho: 0.2
icem:
  beta: 0.0
  population: 50
pi2:
  population: 20
  h: 10.0
cmaes:
  population: null
  sigma0: 0.5
