"""The 3D scene of the slide: the pure view computation (gaps, colours, arrow lengths, the part
profile, from a state snapshot) apart from the viser side that draws it on its own port.

``view`` imports ``controller`` and the standard library only; ``viser_scene`` adds viser.
"""
