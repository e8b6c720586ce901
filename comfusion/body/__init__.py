"""Body model: segment tables, marker sets, gap filling, joint centres, segments and the
kinematic CoM.
"""
