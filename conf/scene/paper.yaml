# The paper's long-range scene (Sec. 2.1, 3.1): camera and scanner 53.9 m from the wall,
# 256x256 pixels over a 0.6 m field of view that excludes the 5x5 scan region, an 8x8-cell
# foam board 0.5 m from the wall behind an occluder. All values are the defaults of
# nlos_render.config.SceneConfig; docs/physics.md ("Default geometry") draws the layout.
defaults:
  - schema
