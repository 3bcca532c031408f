"""A validated render config as Mitsuba 3 XML scenes (``nlos-render export=xml``).

The scene is the one ``transport=mitsuba transport.estimator=path`` renders
(:func:`nlos_render.mitsuba.transport.scene_dict`), written for the stock ``path`` integrator
in a directory:

- ``common.xml``: sensor (the camera, its film and sampler), integrator, wall, target cells
  (or the glyph mesh), board and occluder; ``$spp`` and ``$seed`` are XML defaults;
- ``spot_NNN.xml``: common.xml plus every spot's rectangle, spot NNN emitting: one image of
  the stack, ``mitsuba spot_000.xml`` renders it;
- ``scene.xml``: common.xml plus every spot emitting (the sum of the stack's images);
- ``textures/spot_NNN.exr``: the spot's emitter radiance, W m^-2 sr^-1 (raw, one channel);
- ``meshes/*.ply``: the wall with its holes under the spots (and the glyph mesh).

Radiance is in W m^-2 sr^-1 (mono variants, e.g. ``llvm_ad_mono``; RGB ones load it too). A
specular target needs the project's ``nlos_phong`` plugin, which stock Mitsuba lacks: it is
refused. Same config = same bytes (files are written in a fixed order, numbers with repr).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from omegaconf import DictConfig

from nlos_render.errors import ConfigError

# the XML tag of each plugin type the scene uses
PLUGIN_TAGS = {
    "path": "integrator",
    "perspective": "sensor",
    "hdrfilm": "film",
    "box": "rfilter",
    "independent": "sampler",
    "stratified": "sampler",
    "multijitter": "sampler",
    "ldsampler": "sampler",
    "rectangle": "shape",
    "ply": "shape",
    "diffuse": "bsdf",
    "twosided": "bsdf",
    "uniform": "texture",
    "bitmap": "texture",
    "area": "emitter",
}


class _Writer:
    """Serialises a Mitsuba scene dict; bitmaps and meshes go to files beside the XML."""

    def __init__(self, out_dir: Path):
        self.out = out_dir
        self.meshes: dict[str, str] = {}  # source path -> relative path

    def element(
        self, name: str | None, d: dict, indent: int, ident: str | None = None, owner=None
    ) -> str:
        """One plugin element; ``owner``: the id of the top-level object it belongs to."""
        kind = d["type"]
        if kind not in PLUGIN_TAGS:
            raise ConfigError("export", "xml", f"plugin {kind!r} has no stock Mitsuba form")
        attrs = f" type={quoteattr(kind)}"
        if ident is not None:
            attrs += f" id={quoteattr(ident)}"
        if name is not None:
            attrs += f" name={quoteattr(name)}"
        pad = "    " * indent
        owner = ident or owner
        body = [self.prop(k, v, indent + 1, owner) for k, v in d.items() if k != "type"]
        if not body:
            return f"{pad}<{PLUGIN_TAGS[kind]}{attrs}/>"
        tag = PLUGIN_TAGS[kind]
        return f"{pad}<{tag}{attrs}>\n" + "\n".join(body) + f"\n{pad}</{tag}>"

    def prop(self, name: str, v, indent: int, owner: str | None) -> str:
        import mitsuba as mi

        pad = "    " * indent
        q = quoteattr(name)
        if isinstance(v, dict):
            return self.element(name, v, indent, owner=owner)
        if isinstance(v, bool):
            return f'{pad}<boolean name={q} value="{str(v).lower()}"/>'
        if isinstance(v, int):
            return f'{pad}<integer name={q} value="{v}"/>'
        if isinstance(v, float):
            return f'{pad}<float name={q} value="{v!r}"/>'
        if isinstance(v, str) and name == "filename":
            return f"{pad}<string name={q} value={quoteattr(self.mesh(v))}/>"
        if isinstance(v, str):
            if v.startswith("$"):  # an XML default (spp, seed)
                tag = "integer"
                return f"{pad}<{tag} name={q} value={quoteattr(v)}/>"
            return f"{pad}<string name={q} value={quoteattr(v)}/>"
        if isinstance(v, mi.ScalarTransform4f):
            m = np.array(v.matrix, dtype=np.float64).reshape(4, 4)
            values = " ".join(repr(float(x)) for x in m.ravel())
            matrix = f'{pad}    <matrix value="{values}"/>'
            return f"{pad}<transform name={q}>\n{matrix}\n{pad}</transform>"
        if isinstance(v, mi.Bitmap):
            rel = f"textures/{owner}.exr"
            path = self.out / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            v.write(str(path))  # the dict's in-memory "bitmap" is a file in XML
            return f'{pad}<string name="filename" value={quoteattr(rel)}/>'
        raise TypeError(f"{name}: cannot write {type(v).__name__} to Mitsuba XML")

    def mesh(self, source: str) -> str:
        if source not in self.meshes:
            rel = f"meshes/{'wall' if source.endswith('.wall.ply') else Path(source).stem}.ply"
            (self.out / "meshes").mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, self.out / rel)
            self.meshes[source] = rel
        return self.meshes[source]


def _document(body: list[str], defaults: dict | None = None) -> str:
    head = ['<scene version="3.0.0">']
    head += [f'    <default name="{k}" value="{v}"/>' for k, v in (defaults or {}).items()]
    return "\n".join([*head, *body, "</scene>"]) + "\n"


def export(cfg: DictConfig, out_dir: Path | str) -> Path:
    """Write the scene of the validated render config ``cfg`` as XML into ``out_dir``
    (replacing what an earlier export left there). -> the path of scene.xml."""
    from nlos_render.mitsuba.transport import scene_dict
    from nlos_render.mitsuba.variant import mitsuba
    from nlos_render.pipeline import STREAM_TARGET, glyph_mesh_for, rng_for
    from nlos_render.scene.geometry import Scene
    from nlos_render.scene.spot import SpotProfile
    from nlos_render.scene.targets import make_target

    mitsuba()  # sets the variant
    scene = Scene.from_config(cfg)
    if scene.target_specular != 0.0:
        raise ConfigError(
            "scene.target.specular",
            scene.target_specular,
            "export=xml: stock Mitsuba has no Phong BSDF (nlos_phong is this project's plugin)",
        )
    spot = SpotProfile.from_config(cfg.scene.laser)
    f = make_target(cfg, rng_for(cfg.seed, STREAM_TARGET)).reshape(-1)
    mesh = glyph_mesh_for(cfg, scene)
    depth = int(cfg.transport.max_depth) if cfg.transport.kind == "mitsuba" else 3
    d = scene_dict(
        scene,
        spot,
        None if mesh is not None else f,
        mesh=mesh,
        integrator={"type": "path", "max_depth": depth, "hide_emitters": False},
        spp=0,
        sampler=str(cfg.render.sampler),
        seed=0,
    )
    d["sensor"]["sampler"] |= {"sample_count": "$spp", "seed": "$seed"}
    out = Path(out_dir)
    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    w = _Writer(tmp)
    spots = {k: v for k, v in d.items() if k.startswith("spot_")}
    common = [
        w.element(None, v, 1, ident=None if k in ("sensor", "integrator") else k)
        for k, v in d.items()
        if k != "type" and not k.startswith("spot_")
    ]
    defaults = {"spp": int(cfg.render.spp), "seed": int(cfg.seed)}
    (tmp / "common.xml").write_text(_document(common, defaults))
    emitting = [w.element(None, v, 1, ident=k) for k, v in spots.items()]
    dark = {k: {key: val for key, val in v.items() if key != "emitter"} for k, v in spots.items()}
    include = ['    <include filename="common.xml"/>']
    (tmp / "scene.xml").write_text(_document(include + emitting, defaults))
    for i, key in enumerate(spots):
        body = [
            emitting[j] if j == i else w.element(None, dark[k], 1, ident=k)
            for j, k in enumerate(spots)
        ]
        (tmp / f"{key}.xml").write_text(_document(include + body, defaults))
    shutil.rmtree(out, ignore_errors=True)
    tmp.rename(out)
    return out / "scene.xml"


def main(argv: list[str] | None = None) -> int:
    """``python -m nlos_render.mitsuba.scene_xml OUT_DIR [overrides...]``: export a config."""
    import sys

    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from nlos_render.config import CONF_DIR, register_configs, validate, without_hydra

    args = sys.argv[1:] if argv is None else argv
    if not args:
        print(
            "usage: python -m nlos_render.mitsuba.scene_xml OUT_DIR [overrides...]", file=sys.stderr
        )
        return 2
    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(version_base="1.3", config_dir=CONF_DIR):
        cfg = without_hydra(compose(config_name="render", overrides=args[1:]))
    try:
        validate(cfg)
        path = export(cfg, args[0])
    except ConfigError as err:
        print(f"nlos-render: invalid config: {err}", file=sys.stderr)
        return 2
    print(f"nlos-render: Mitsuba XML scene in {path.parent} (scene.xml, spot_NNN.xml)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
