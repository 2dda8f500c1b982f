# web: see README
