"""Offscreen RGB, metric depth and instance segmentation from one MuJoCo camera.

Settings are chosen for a software renderer: no shadows, no multisampling
(both cost several times the whole frame on Mesa's llvmpipe), one scene update
shared by the passes, and depth and segmentation read from one pass (MuJoCo draws
depth in segmentation colours anyway). Collision geoms (group 3) are never drawn.
"""

from __future__ import annotations

import mujoco
import numpy as np

from scenes.camera import CameraIntrinsics

SHOWN_GEOM_GROUPS = (1, 1, 1, 0, 0, 0)  # groups 0-2 visible; 3 holds collision geoms


def _colour_index(ids: np.ndarray) -> np.ndarray:
    """(H, W) int of (H, W, 3) uint8 segmentation colours, red the lowest byte."""
    index = ids[..., 0].astype(np.int32)
    index |= ids[..., 1].astype(np.int32) << 8
    index |= ids[..., 2].astype(np.int32) << 16
    return index


class FrameRenderer:
    """Renders one camera of a compiled model; holds an OpenGL context until closed."""

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: str,
        intrinsics: CameraIntrinsics,
        geom_to_instance: np.ndarray,
    ):
        self.model = model
        self.camera = camera
        self.intrinsics = intrinsics
        self.geom_to_instance = geom_to_instance.astype(np.int32)
        self._renderer = mujoco.Renderer(model, intrinsics.height, intrinsics.width)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = SHOWN_GEOM_GROUPS
        self._option.sitegroup[:] = 0
        self._far = model.vis.map.zfar * model.stat.extent

    def update(self, data: mujoco.MjData) -> None:
        """Take the scene's state; the passes below then draw it."""
        self._renderer.update_scene(data, camera=self.camera, scene_option=self._option)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False

    def _instances(self, raw: np.ndarray) -> np.ndarray:
        objid, objtype = raw[..., 0], raw[..., 1]
        is_geom = objtype == int(mujoco.mjtObj.mjOBJ_GEOM)
        out = np.zeros(objid.shape, np.int32)
        out[is_geom] = self.geom_to_instance[objid[is_geom]]
        return out

    def rgb(self) -> np.ndarray:
        """(H, W, 3) uint8."""
        return self._renderer.render()

    def depth(self) -> np.ndarray:
        """(H, W) float32 z-depth in metres, 0 where nothing was hit."""
        self._renderer.enable_depth_rendering()
        try:
            depth = self._renderer.render()
        finally:
            self._renderer.disable_depth_rendering()
        depth[depth >= 0.99 * self._far] = 0.0
        return depth

    def segmentation(self) -> np.ndarray:
        """(H, W) int32 instance id per pixel, 0 for background."""
        self._renderer.enable_segmentation_rendering()
        try:
            return self._instances(self._renderer.render())
        finally:
            self._renderer.disable_segmentation_rendering()

    def depth_and_segmentation(self) -> tuple[np.ndarray, np.ndarray]:
        """`depth()` and `segmentation()` from one pass: mujoco.Renderer draws its depth pass in
        segmentation colours (for depth's precision far away), so the colour buffer that pass
        leaves holds the segmentation pass's image. The same arrays, bit for bit, without the
        second pass (tests/test_rendering.py)."""
        depth = self.depth()
        r = self._renderer
        ids = np.empty((self.intrinsics.height, self.intrinsics.width, 3), np.uint8)
        if r._gl_context:  # noqa: SLF001 - the pass just drawn, read again
            r._gl_context.make_current()  # noqa: SLF001
        mujoco.mjr_readPixels(ids, None, r._rect, r._mjr_context)  # noqa: SLF001
        if r._gl_context:  # noqa: SLF001 - as mujoco.Renderer: EGL's rows come bottom first
            ids = np.flipud(ids)
        return depth, self._instance_of_colour()[_colour_index(ids)]

    def _instance_of_colour(self) -> np.ndarray:
        """The instance of each segmentation colour of the scene drawn (colour k + 1: the k-th
        drawn geom; 0: background), as `segmentation()` maps them."""
        scene = self._renderer.scene
        table = np.zeros(scene.ngeom + 1, np.int32)
        geom = int(mujoco.mjtObj.mjOBJ_GEOM)
        for g in scene.geoms[: scene.ngeom]:
            if g.segid != -1 and g.objtype == geom:
                table[g.segid + 1] = self.geom_to_instance[g.objid]
        return table

    def render(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB, depth and segmentation of one state, sharing one scene update."""
        self.update(data)
        rgb = self.rgb()
        depth, seg = self.depth_and_segmentation()
        return rgb, depth, seg

    def render_isolated(
        self, data: mujoco.MjData, instances: list[int]
    ) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Each instance's unoccluded mask and depth: the scene drawn with that instance's geoms
        alone (one depth pass each, its segmentation read from the same pass)."""
        self.update(data)
        scene = self._renderer.scene
        geoms = [scene.geoms[i] for i in range(scene.ngeom)]
        owner = np.array(
            [
                self.geom_to_instance[g.objid] if g.objtype == int(mujoco.mjtObj.mjOBJ_GEOM) else 0
                for g in geoms
            ]
        )
        saved = np.array([g.pos.copy() for g in geoms])
        # Hidden geoms are moved far behind the camera, outside the view frustum.
        cam = scene.camera[0]
        behind = np.asarray(cam.pos) - 1e3 * np.asarray(cam.forward)
        alone = {}
        try:
            for inst in instances:
                for k, (g, own) in enumerate(zip(geoms, owner, strict=True)):
                    g.pos[:] = saved[k] if own == inst else behind
                depth, seg = self.depth_and_segmentation()
                mask = seg == inst
                alone[inst] = (mask, np.where(mask, depth, 0.0).astype(np.float32))
        finally:
            for k, g in enumerate(geoms):
                g.pos[:] = saved[k]
        return alone

    def close(self) -> None:
        self._renderer.close()
