# rig: see README
