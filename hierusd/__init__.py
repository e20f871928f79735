"""
hierusd: USD scene hierarchies from symbol/instance tables and articulated models,
composed-transform inspection, and a headless software rasteriser.

Everything the ``hierusd`` command line does is one call here. Names are loaded
lazily, so ``import hierusd.raster`` needs neither pxr nor OpenImageIO.
"""
from __future__ import annotations

import importlib

from ._version import __version__

# public name -> module that defines it
_API = {
    # errors / values
    "InputError": "errors",
    "HierusdError": "errors",
    "WRITE_ERRNOS": "_fs",  # errno values of a write that are the user's to fix: one line, exit 2
    "check_not_input": "_fs",
    # L1 math
    "trs": "geometry.xforms",
    "decompose_trs": "geometry.xforms",
    "linear_array": "geometry.arrays",
    "radial_array": "geometry.arrays",
    "build_primitive": "geometry.primitives",
    "primitive_params": "geometry.primitives",
    "PRIMITIVE_DEFAULTS": "geometry.primitives",
    "MeshData": "geometry.meshes",
    "load_mesh_file": "geometry.meshscene",
    "read_mesh_scene": "geometry.meshscene",
    # stages
    "new_stage": "usd.stageio",
    "open_stage": "usd.stageio",
    "save_stage": "usd.stageio",
    "check_usd_output": "usd.stageio",
    "resolve_time": "usd.stageio",  # the one time rule of every command
    "take_usd_diagnostics": "usd.diagnostics",  # USD's own warnings, one line each, once
    "TIME_RULE": "usd.stageio",
    "AUTO_TIME": "usd.stageio",
    "stage_files": "usd.stageio",  # the files a stage reads (no output may replace one)
    "SymbolSpec": "authoring.symbols",
    "define_symbol": "authoring.symbols",
    "symbol_spec": "authoring.symbols",
    "define_mesh": "authoring.meshstage",
    # tables
    "read_table": "inputs.tables",
    "convert_table": "authoring.convert",
    "stage_to_table": "authoring.convert",
    "stage_symbols": "authoring.convert",
    "write_table": "authoring.convert",
    "format_table": "authoring.convert",
    "read_symbols": "inputs.tables",
    "Table": "inputs.tablevalues",
    "ArrayParts": "geometry.arrays",
    "linear_parts": "geometry.arrays",
    "radial_parts": "geometry.arrays",
    "author_clone": "authoring.clones",
    # inspection
    "world_transforms": "inspection.transforms",
    "explain_transform": "inspection.explain",
    "instance_transforms": "inspection.transforms",
    "flatten_stage": "inspection.flatten",
    "check_stage": "inspection.check",
    "list_validators": "inspection.check",
    "write_xforms": "inspection.transforms",
    # hierarchies and articulated models
    "Node": "inputs.model",
    "build_model": "authoring.hierarchy",
    "load_model": "authoring.hierarchy",
    "load_urdf": "inputs.urdfmodel",
    "read_urdf": "inputs.urdf",
    "set_pose": "authoring.articulation",
    "read_pose": "authoring.articulation",
    "animate": "authoring.articulation",
    "traverse_dfs": "inspection.traversal",
    "traverse_bfs": "inspection.traversal",
    "traverse_dfs_recursive": "inspection.traversal",
    "stage_tree": "inspection.traversal",
    "format_tree": "inspection.traversal",
    "Model": "inputs.model",
    "DOF": "inputs.model",
    "Op": "inputs.model",
    "Geometry": "inputs.model",
    "Animation": "inputs.model",
    "model_from_json": "inputs.modelfile",
    "stage_dofs": "authoring.articulation",
    "DofInfo": "authoring.articulation",
    "save_pose": "authoring.articulation",
    "load_pose": "authoring.articulation",
    "author_physics_joints": "authoring.articulation",
    # rendering
    "extract_scene": "render.extract",
    "camera_from_usd": "render.extract",
    "render_stage": "render.stage",
    "render_time": "render.stage",
    "render_turntable": "turntable.render",
    "batch_turntables": "batch.run",
    "BatchReport": "batch.report",
    "collect_stages": "batch.inputs",
    "find_assets": "batch.discover",  # which layers of an asset repository are assets, and their names
    "Asset": "batch.discover",
    "parse_shard": "batch.inputs",
    "select_shard": "batch.inputs",
    "run_unit": "batch.units",
    "start_worker_server": "batch.workers",  # the batch workers' fork server, started early (hierusd turntable --jobs N)
    "run_units": "batch.distributed",  # the same units on a Dask cluster (pip install hierusd[dask])
    "cluster_slots": "batch.distributed",
    "TurntableOptions": "turntable.plan",
    "TurntableResult": "turntable.render",
    "Thresholds": "turntable.golden",
    "frame_names": "turntable.plan",
    "write_difference": "turntable.golden",
    "write_image": "images.imageio",
    "read_image": "images.imageio",
    "compare_images": "images.imageio",
    "read_channels": "images.imageio",
    "read_metadata": "images.imageio",
    "write_animation": "images.imageio",
    "contact_sheet": "images.imageio",
    "CompareResult": "images.imageio",
    "check_image_file": "images.imageio",
    # cameras (L1) and the rasteriser (L2, lazily: needs numba)
    "Camera": "geometry.camera",
    "look_at": "geometry.camera",
    "frame_bounds": "geometry.camera",
    "orbit_cameras": "geometry.camera",
    "projection_matrix": "geometry.camera",
    "MeshBatch": "geometry.drawlist",
    "MAX_SIZE": "geometry.drawlist",  # the largest frame side the rasteriser draws
    "AOVS": "geometry.drawlist",
    "MAX_AA": "geometry.drawlist",  # the anti-aliasing range of every command: 1..MAX_AA
    "MAX_SAMPLES": "geometry.drawlist",  # the most samples (w x h x aa^2) a frame may take
    "MAX_FRAME_BYTES": "geometry.drawlist",  # the most memory a frame may be estimated to need
    "MAX_DEPTH": "_inputs",  # the deepest parent chain built or walked
    "DEFAULT_VIEW": "render.stage",  # the automatic camera's azimuth, elevation and fov
    "DrawList": "geometry.drawlist",
    "rasterize": "raster",
    "warmup_kernels": "raster",  # compile every kernel into numba's cache (hierusd warmup)
    "Frame": "raster",
    "Lights": "raster",
    "Lighting": "raster.lighting",
    "LIGHTING_MODES": "geometry.looks",  # --lights: auto, stage, camera, studio, none
    # interactive posing
    "make_poser": "poser.http",
    "PoserSession": "poser.session",
}

__all__ = sorted(_API) + ["__version__"]


def _register_usd_schemas() -> None:
    """
    Register the DOF schema plugin with USD now, where USD is installed.

    USD builds its schema registry once, on first use; a plugin registered after that is
    never seen. So the registration happens on ``import hierusd``, before any stage this
    process opens, and not later in whichever module first needs it: through
    ``PXR_PLUGINPATH_NAME`` while USD is not loaded yet (nothing imported), else with the
    running plugin registry. Without pxr (``hierusd.raster`` on its own) nothing is done.
    """
    import importlib.util

    try:
        have_usd = importlib.util.find_spec("pxr") is not None
    except (ImportError, ValueError):  # a blocked or broken pxr counts as none
        have_usd = False
    if have_usd:
        from .usd import schema  # noqa: F401  (registers on import)


_register_usd_schemas()


def __getattr__(name: str):
    mod = _API.get(name)
    if mod is None:
        raise AttributeError(f"module 'hierusd' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"hierusd.{mod}"), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
