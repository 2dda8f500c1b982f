# plantsim: see README
