# bus: see README
