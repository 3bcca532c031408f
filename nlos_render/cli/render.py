"""``nlos-render``: render one scene's stack (Hydra app; ``-m`` sweeps over any key).

Values are validated before Hydra creates the run directory (a callback), so a bad value
prints one line naming the key and exits 2 with nothing written.
"""

from __future__ import annotations

import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from nlos_render.cli import CONF_DIR, ValidatingCallback, fail
from nlos_render.config import ConfigError, register_configs, validate


class ValidateConfig(ValidatingCallback):
    """Validate the composed render config before anything is written."""

    app = "nlos-render"

    def check(self, task: DictConfig, config: DictConfig, run_dir: str) -> None:
        validate(task)


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="render")
def app(cfg: DictConfig) -> None:
    from nlos_render import pipeline
    from nlos_render.progress import configure

    configure(cfg.progress)
    t0 = time.perf_counter()
    outdir = Path(HydraConfig.get().runtime.output_dir)
    try:  # values that only the computation can reject (e.g. a power that overflows float32)
        rendered = pipeline.render(cfg)
    except ConfigError as err:
        fail("nlos-render", err, str(outdir))
    pipeline.write(rendered, outdir)
    if cfg.export == "xml":
        from nlos_render.mitsuba.scene_xml import export

        try:
            export(cfg, outdir / "mitsuba")
        except ConfigError as err:
            fail("nlos-render", err, str(outdir))
    sc = rendered.scene
    L, H, W = rendered.y.shape
    m = rendered.transport.to_meta()
    what = (
        f"{m['form']} ({m['dtype']})"
        if m["kind"] == "analytic"
        else f"{m['estimator']}, {m['spp']} spp, {m['variant']}"
    )
    auto = "auto -> " if cfg.transport.kind == "auto" else ""
    print(
        f"nlos-render: {L} spots x {H}x{W} px, {sc.n_cells} cells, "
        f"transport {auto}{m['kind']}/{what}"
    )
    if m["kind"] == "mitsuba" and m["estimator"] == "targeted":  # the closed form's default
        print(
            "  three bounces only (wall -> lit cell -> spot); every wall <-> board order, as "
            "transport=analytic renders: transport.estimator=cell_paths transport.max_depth=9"
        )
    print(
        f"  peak radiance {rendered.y.max():.4g} W m^-2 sr^-1, "
        f"transport {rendered.timings['transport_s']:.2f} s, total "
        f"{time.perf_counter() - t0:.2f} s"
    )
    if rendered.noise is not None:
        snr = rendered.noise.snr_db(rendered.y, rendered.background)
        print(
            f"  noise: {rendered.noise.k:.4g} e- per W m^-2 sr^-1, average SNR "
            f"{snr.mean():.2f} dB, background subtraction "
            f"{rendered.noise.background_subtraction}"
        )
    if rendered.singular_values is not None:
        sv = rendered.singular_values["all"]
        print(f"  cond(A), all spots stacked: {sv[0] / sv[-1]:.3g}")
    if cfg.export == "xml":
        print(
            f"  Mitsuba XML: {outdir / 'mitsuba'} (scene.xml, spot_NNN.xml: `mitsuba spot_000.xml`)"
        )
    print(f"  outputs: {outdir}")


def main() -> None:
    register_configs()
    app()


if __name__ == "__main__":
    main()
