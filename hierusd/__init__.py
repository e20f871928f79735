"""
hierusd: USD scene hierarchies from symbol/instance tables and articulated models,
composed-transform inspection, and a headless software rasteriser.

Everything the ``hierusd`` command line does is one call here. Names are loaded
lazily, so ``import hierusd.raster`` needs neither pxr nor OpenImageIO.
"""
from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it
_API = {
    # errors / values
    "InputError": "errors",
    "HierusdError": "errors",
    # L1 math
    "trs": "xforms",
    "decompose_trs": "xforms",
    "linear_array": "arrays",
    "radial_array": "arrays",
    "build_primitive": "primitives",
    "primitive_params": "primitives",
    "PRIMITIVE_DEFAULTS": "primitives",
    "MeshData": "meshes",
    "load_mesh_file": "meshes",
    # stages
    "new_stage": "stageio",
    "open_stage": "stageio",
    "save_stage": "stageio",
    "check_usd_output": "stageio",
    "SymbolSpec": "symbols",
    "define_symbol": "symbols",
    "symbol_spec": "symbols",
    "define_mesh": "symbols",
    # tables
    "read_table": "tables",
    "convert_table": "convert",
    "stage_to_table": "convert",
    "stage_symbols": "convert",
    "write_table": "convert",
    "format_table": "convert",
    "read_symbols": "tables",
    "Table": "tablevalues",
    "ArrayParts": "arrays",
    "linear_parts": "arrays",
    "radial_parts": "arrays",
    "author_clone": "clones",
    # inspection
    "world_transforms": "inspection",
    "explain_transform": "inspection",
    "instance_transforms": "inspection",
    "flatten_stage": "inspection",
    "check_stage": "inspection",
    "write_xforms": "inspection",
    # hierarchies and articulated models
    "Node": "hierarchy",
    "build_model": "hierarchy",
    "load_model": "hierarchy",
    "set_pose": "articulation",
    "read_pose": "articulation",
    "animate": "articulation",
    "traverse_dfs": "traversal",
    "traverse_bfs": "traversal",
    "traverse_dfs_recursive": "traversal",
    "stage_tree": "traversal",
    "format_tree": "traversal",
    "Model": "model",
    "DOF": "model",
    "Op": "model",
    "Geometry": "model",
    "Animation": "model",
    "model_from_json": "modelfile",
    "stage_dofs": "articulation",
    "DofInfo": "articulation",
    "save_pose": "articulation",
    "load_pose": "articulation",
    "author_physics_joints": "articulation",
    # rendering
    "extract_scene": "extract",
    "camera_from_usd": "extract",
    "render_stage": "render",
    "render_time": "render",
    "render_turntable": "turntable",
    "batch_turntables": "batch",
    "BatchReport": "batchreport",
    "collect_stages": "batchinputs",
    "parse_shard": "batchinputs",
    "select_shard": "batchinputs",
    "run_unit": "batch",
    "start_worker_server": "workers",  # the batch workers' fork server, started early (hierusd turntable --jobs N)
    "run_units": "distributed",  # the same units on a Dask cluster (pip install hierusd[dask])
    "cluster_slots": "distributed",
    "TurntableOptions": "turntableplan",
    "TurntableResult": "turntable",
    "Thresholds": "turntable",
    "frame_names": "turntableplan",
    "write_difference": "golden",
    "write_image": "imageio",
    "read_image": "imageio",
    "compare_images": "imageio",
    "read_channels": "imageio",
    "read_metadata": "imageio",
    "write_animation": "imageio",
    "contact_sheet": "imageio",
    "CompareResult": "imageio",
    # cameras (L1) and the rasteriser (L2, lazily: needs numba)
    "Camera": "camera",
    "look_at": "camera",
    "frame_bounds": "camera",
    "orbit_cameras": "camera",
    "projection_matrix": "camera",
    "MeshBatch": "drawlist",
    "DrawList": "drawlist",
    "rasterize": "raster",
    "Frame": "raster",
    "Lights": "raster",
    # interactive posing
    "make_poser": "poser",
    "PoserSession": "poser",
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
        from . import schema  # noqa: F401  (registers on import)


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
