#!/usr/bin/env python3
"""Render an independent validation image set for skibot's gate-fence detector with Blender
(bpy, Cycles on CPU), in the layout of docs/vision-set.md (frames + truth.json).

    python3 render_set.py --out DIR --frames N --seed S [--jobs J] [--samples 16] [--quality 90]

Every frame is built from scratch from (seed, frame index), so a seed gives the same set
(up to Cycles' own floating point on another machine) whatever --jobs is.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

W, H = 320, 200
FOV_DEG = 78.0
FENCE_W, FENCE_H = 0.6, 0.4
FENCE_LIFT = 0.05  # panel's bottom edge above the snow
POLE_LEN, POLE_R = 1.2, 0.011
LIGHTS = ["sun", "low_sun", "overcast", "flat", "fog"]


def srgb_to_lin(c):
    c = np.asarray(c, float) / 255.0
    return tuple(np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4))


# Real-world-ish fence colours (sRGB): saturated, faded, darker; hue of the blues ~205-228 deg.
BLUES = [(0, 70, 160), (10, 90, 185), (30, 80, 140), (70, 120, 180), (100, 140, 190),
         (20, 45, 100), (0, 55, 130), (45, 100, 170)]
REDS = [(200, 20, 30), (220, 40, 40), (180, 30, 35), (200, 100, 100), (215, 120, 110),
        (120, 15, 20), (160, 20, 25), (230, 60, 45)]


# --------------------------------------------------------------------------------------------
# Snow surface: z = -x tan(slope) + value noise (a few cm).  The same function builds the mesh
# and places the fences, so they stand on the rendered snow.
# --------------------------------------------------------------------------------------------
class Terrain:
    def __init__(self, rng, slope_deg):
        self.tan = math.tan(math.radians(slope_deg))
        # (lattice spacing m, amplitude m)
        self.octaves = [(6.0, rng.uniform(0.02, 0.05)), (2.0, rng.uniform(0.015, 0.03)),
                        (0.8, rng.uniform(0.005, 0.015))]
        self.lat = [rng.uniform(-1, 1, (64, 64)) for _ in self.octaves]
        self.off = [rng.uniform(0, 64, 2) for _ in self.octaves]

    def bumps(self, x, y):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        z = np.zeros(np.broadcast(x, y).shape)
        for (sp, amp), lat, off in zip(self.octaves, self.lat, self.off):
            gx = x / sp + off[0]
            gy = y / sp + off[1]
            ix = np.floor(gx).astype(int)
            iy = np.floor(gy).astype(int)
            fx = gx - ix
            fy = gy - iy
            sx = fx * fx * (3 - 2 * fx)
            sy = fy * fy * (3 - 2 * fy)
            a = lat[ix % 64, iy % 64]
            b = lat[(ix + 1) % 64, iy % 64]
            c = lat[ix % 64, (iy + 1) % 64]
            d = lat[(ix + 1) % 64, (iy + 1) % 64]
            z = z + amp * ((a * (1 - sx) + b * sx) * (1 - sy) + (c * (1 - sx) + d * sx) * sy)
        return z

    def height(self, x, y):
        return -np.asarray(x, float) * self.tan + self.bumps(x, y)


def build_frame(i, seed, out_dir, samples, quality):
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Matrix, Vector

    rng = np.random.default_rng([seed, i])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene

    # ---------------- render settings ----------------
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.seed = int(rng.integers(0, 2**31 - 1))
    scene.cycles.max_bounces = 4
    scene.cycles.diffuse_bounces = 2
    scene.cycles.glossy_bounces = 2
    scene.cycles.transmission_bounces = 0
    scene.cycles.volume_bounces = 0
    scene.cycles.transparent_max_bounces = 2
    scene.cycles.caustics_reflective = False
    scene.cycles.caustics_refractive = False
    scene.cycles.use_denoising = True
    try:
        scene.cycles.denoiser = "OPENIMAGEDENOISE"
    except Exception:
        pass
    scene.render.resolution_x = W
    scene.render.resolution_y = H
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = 1.0
    scene.render.pixel_aspect_y = 1.0
    scene.render.film_transparent = False
    scene.render.image_settings.file_format = "JPEG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.quality = quality
    try:
        scene.view_settings.view_transform = "Standard"
    except Exception:
        pass
    scene.view_settings.look = "None"
    exposure = float(rng.uniform(-1.0, 1.0))
    scene.view_settings.exposure = exposure
    scene.view_settings.gamma = 1.0

    # ---------------- light ----------------
    light = LIGHTS[i % len(LIGHTS)] if rng.uniform() < 0.8 else LIGHTS[int(rng.integers(0, 5))]
    # white balance shift: warm/cool and green/magenta, applied to sun and sky
    wb_t = rng.uniform(-0.08, 0.08)
    wb_g = rng.uniform(-0.04, 0.04)
    wb = np.array([1 + wb_t - wb_g / 2, 1 + wb_g, 1 - wb_t - wb_g / 2])
    sun_az = rng.uniform(0, 2 * math.pi)
    fog_len = None
    if light == "sun":
        sun_el = rng.uniform(30, 65)
        sun_col = np.array([1.0, 0.97, 0.92])
        sun_str = 1.15 / math.sin(math.radians(sun_el)) * rng.uniform(0.85, 1.15)
        zen, hor = np.array([0.10, 0.25, 0.75]), np.array([0.55, 0.70, 0.95])
        sky_str = rng.uniform(0.4, 0.6)
    elif light == "low_sun":
        sun_el = rng.uniform(4, 14)
        sun_col = np.array([1.0, 0.78, 0.55])
        sun_str = rng.uniform(2.5, 4.0)
        zen, hor = np.array([0.12, 0.22, 0.6]), np.array([0.90, 0.78, 0.68])
        sky_str = rng.uniform(0.45, 0.7)
    elif light == "overcast":
        sun_el = None
        zen, hor = np.array([0.70, 0.72, 0.76]), np.array([0.85, 0.86, 0.88])
        sky_str = rng.uniform(0.6, 0.8)
    elif light == "flat":
        sun_el = rng.uniform(20, 50)  # sun through thick cloud: huge, weak disc
        sun_col = np.array([1.0, 1.0, 1.0])
        sun_str = rng.uniform(0.25, 0.5)
        zen, hor = np.array([0.88, 0.89, 0.92]), np.array([0.93, 0.93, 0.94])
        sky_str = rng.uniform(0.55, 0.7)
        fog_len = rng.uniform(120, 250)
    else:  # fog
        sun_el = None if rng.uniform() < 0.6 else rng.uniform(20, 50)
        sun_col = np.array([1.0, 0.98, 0.95])
        sun_str = rng.uniform(0.4, 1.0)
        zen, hor = np.array([0.80, 0.82, 0.85]), np.array([0.86, 0.87, 0.89])
        sky_str = rng.uniform(0.55, 0.75)
        fog_len = rng.uniform(18, 45)
    fog_col = tuple(hor * wb * sky_str) if fog_len else None

    world = bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    wn = world.node_tree.nodes
    wl = world.node_tree.links
    wn.clear()
    tc = wn.new("ShaderNodeTexCoord")
    sep = wn.new("ShaderNodeSeparateXYZ")
    ramp = wn.new("ShaderNodeValToRGB")
    bg = wn.new("ShaderNodeBackground")
    wout = wn.new("ShaderNodeOutputWorld")
    wl.new(tc.outputs["Generated"], sep.inputs[0])
    wl.new(sep.outputs["Z"], ramp.inputs["Fac"])
    ramp.color_ramp.elements[0].position = 0.0
    ramp.color_ramp.elements[0].color = (*(hor * wb), 1.0)
    ramp.color_ramp.elements[1].position = 0.6
    ramp.color_ramp.elements[1].color = (*(zen * wb), 1.0)
    wl.new(ramp.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = sky_str
    wl.new(bg.outputs["Background"], wout.inputs["Surface"])

    if sun_el is not None:
        sd = bpy.data.lights.new("Sun", "SUN")
        sd.energy = sun_str
        sd.color = tuple(np.clip(sun_col * wb, 0, 2))
        sd.angle = math.radians(0.6 if light != "flat" else 40.0)
        so = bpy.data.objects.new("Sun", sd)
        scene.collection.objects.link(so)
        # sun direction: light travels along -Z of the object
        el = math.radians(sun_el)
        to_sun = Vector((math.cos(el) * math.cos(sun_az), math.cos(el) * math.sin(sun_az),
                         math.sin(el)))
        so.rotation_euler = to_sun.to_track_quat("Z", "Y").to_euler()

    # ---------------- materials ----------------
    def material(name, rgb, rough=0.5, sss=0.0, spec=0.5, coat=0.0, bump=0.0, emit=None):
        m = bpy.data.materials.new(name)
        m.use_nodes = True
        nt = m.node_tree
        nodes, links = nt.nodes, nt.links
        nodes.clear()
        out = nodes.new("ShaderNodeOutputMaterial")
        p = nodes.new("ShaderNodeBsdfPrincipled")
        p.inputs["Base Color"].default_value = (*rgb, 1.0)
        p.inputs["Roughness"].default_value = rough
        p.inputs["Specular IOR Level"].default_value = spec
        if sss > 0:
            p.inputs["Subsurface Weight"].default_value = sss
            p.inputs["Subsurface Radius"].default_value = (0.6, 0.8, 1.0)
            p.inputs["Subsurface Scale"].default_value = 0.02
        if coat > 0:
            p.inputs["Coat Weight"].default_value = coat
            p.inputs["Coat Roughness"].default_value = 0.05
        if bump > 0:
            nz = nodes.new("ShaderNodeTexNoise")
            nz.inputs["Scale"].default_value = 6.0
            nz.inputs["Detail"].default_value = 4.0
            bp = nodes.new("ShaderNodeBump")
            bp.inputs["Strength"].default_value = bump
            bp.inputs["Distance"].default_value = 0.02
            links.new(nz.outputs["Fac"], bp.inputs["Height"])
            links.new(bp.outputs["Normal"], p.inputs["Normal"])
        shader = p.outputs["BSDF"]
        if fog_len:
            # distance fog in the shader: mix toward the horizon's colour, 1 - exp(-d / L)
            cam = nodes.new("ShaderNodeCameraData")
            mul = nodes.new("ShaderNodeMath")
            mul.operation = "MULTIPLY"
            mul.inputs[1].default_value = -1.0 / fog_len
            ex = nodes.new("ShaderNodeMath")
            ex.operation = "EXPONENT"
            one = nodes.new("ShaderNodeMath")
            one.operation = "SUBTRACT"
            one.inputs[0].default_value = 1.0
            links.new(cam.outputs["View Distance"], mul.inputs[0])
            links.new(mul.outputs[0], ex.inputs[0])
            links.new(ex.outputs[0], one.inputs[1])
            em = nodes.new("ShaderNodeEmission")
            em.inputs["Color"].default_value = (*fog_col, 1.0)
            em.inputs["Strength"].default_value = 1.0
            mix = nodes.new("ShaderNodeMixShader")
            links.new(one.outputs[0], mix.inputs["Fac"])
            links.new(shader, mix.inputs[1])
            links.new(em.outputs["Emission"], mix.inputs[2])
            shader = mix.outputs["Shader"]
        links.new(shader, out.inputs["Surface"])
        return m

    def mesh_obj(name, verts, faces, mat):
        me = bpy.data.meshes.new(name)
        me.from_pydata([tuple(map(float, v)) for v in verts], [], faces)
        me.update()
        ob = bpy.data.objects.new(name, me)
        scene.collection.objects.link(ob)
        me.materials.append(mat)
        return ob

    def box(name, centre, size, mat, yaw=0.0):
        sx, sy, sz = (s / 2 for s in size)
        v = np.array([[-sx, -sy, -sz], [sx, -sy, -sz], [sx, sy, -sz], [-sx, sy, -sz],
                      [-sx, -sy, sz], [sx, -sy, sz], [sx, sy, sz], [-sx, sy, sz]])
        c, s = math.cos(yaw), math.sin(yaw)
        v = v @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) + np.asarray(centre)
        f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
        return mesh_obj(name, v, f, mat)

    def cylinder(name, base, height, radius, mat, n=12, top_radius=None):
        tr = radius if top_radius is None else top_radius
        ang = np.linspace(0, 2 * math.pi, n, endpoint=False)
        bot = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(n)], 1)
        if tr > 0:
            top = np.stack([tr * np.cos(ang), tr * np.sin(ang), np.full(n, height)], 1)
            v = np.vstack([bot, top]) + np.asarray(base)
            f = [(k, (k + 1) % n, n + (k + 1) % n, n + k) for k in range(n)]
            f += [tuple(range(n - 1, -1, -1)), tuple(range(n, 2 * n))]
        else:
            v = np.vstack([bot, [[0, 0, height]]]) + np.asarray(base)
            f = [(k, (k + 1) % n, n) for k in range(n)] + [tuple(range(n - 1, -1, -1))]
        ob = mesh_obj(name, v, f, mat)
        ob.data.shade_smooth()
        return ob

    # ---------------- snow ----------------
    slope_deg = float(rng.uniform(7.0, 12.0))
    terr = Terrain(rng, slope_deg)
    xs = np.concatenate([np.arange(-6.0, 32.0, 0.15), np.arange(32.0, 60.0, 0.4),
                         np.arange(60.0, 260.0, 2.0)])
    ys = np.concatenate([np.arange(-80.0, -12.0, 2.0), np.arange(-12.0, 12.0, 0.15),
                         np.arange(12.0, 80.01, 2.0)])
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    gz = terr.height(gx, gy)
    verts = np.stack([gx, gy, gz], -1).reshape(-1, 3)
    nx, ny = len(xs), len(ys)
    idx = np.arange(nx * ny).reshape(nx, ny)
    quads = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], -1).reshape(-1, 4)
    me = bpy.data.meshes.new("Snow")
    me.vertices.add(len(verts))
    me.vertices.foreach_set("co", verts.astype(np.float32).ravel())
    me.loops.add(quads.size)
    me.loops.foreach_set("vertex_index", quads.astype(np.int32).ravel())
    me.polygons.add(len(quads))
    me.polygons.foreach_set("loop_start", (np.arange(len(quads)) * 4).astype(np.int32))
    me.update(calc_edges=True)
    me.validate()
    snow_tint = rng.uniform(-0.03, 0.03)
    snow_mat = material("Snow", (0.80 - snow_tint, 0.84, 0.90 + snow_tint), rough=0.55,
                        sss=0.15, spec=0.4, bump=0.15)
    me.materials.append(snow_mat)
    me.shade_smooth()
    snow = bpy.data.objects.new("Snow", me)
    scene.collection.objects.link(snow)

    # ---------------- camera ----------------
    cam_y = float(rng.uniform(-0.6, 0.6))
    cam_x = 0.0
    cam_h = float(rng.uniform(0.75, 0.95))
    cam_pos = np.array([cam_x, cam_y, float(terr.height(cam_x, cam_y)) + cam_h])
    heading = math.radians(rng.uniform(-15, 15))
    pitch = math.radians(rng.uniform(4, 12))
    roll = math.radians(rng.uniform(-25, 25))
    f = np.array([math.cos(pitch) * math.cos(heading), math.cos(pitch) * math.sin(heading),
                  -math.sin(pitch)])
    u0 = np.array([math.sin(pitch) * math.cos(heading), math.sin(pitch) * math.sin(heading),
                   math.cos(pitch)])
    r0 = np.cross(f, u0)
    r = math.cos(roll) * r0 - math.sin(roll) * u0  # positive roll: the right side goes down
    u = math.cos(roll) * u0 + math.sin(roll) * r0
    cd = bpy.data.cameras.new("Cam")
    cd.type = "PERSP"
    cd.sensor_fit = "HORIZONTAL"
    cd.sensor_width = 36.0
    cd.angle = math.radians(FOV_DEG)
    cd.shift_x = cd.shift_y = 0.0
    cd.clip_start = 0.05
    cd.clip_end = 1000.0
    co = bpy.data.objects.new("Cam", cd)
    scene.collection.objects.link(co)
    rot = np.stack([r, u, -f], 1)  # Blender camera: x right, y up, looks along -z
    mw = Matrix.Identity(4)
    for a in range(3):
        for b in range(3):
            mw[a][b] = float(rot[a, b])
        mw[a][3] = float(cam_pos[a])
    co.matrix_world = mw
    scene.camera = co
    # the conventions, measured back from the matrix actually used
    pitch_deg = math.degrees(math.asin(-f[2]))
    roll_deg = math.degrees(math.atan2(-r[2], u[2]))
    fh = np.array([f[0], f[1], 0.0])
    fh /= np.linalg.norm(fh)
    left_h = np.cross([0.0, 0.0, 1.0], fh)

    # ---------------- fences ----------------
    n_f = int(rng.integers(3, 7))
    x = float(rng.uniform(3.0, 5.0))
    side = 1 if rng.uniform() < 0.5 else -1
    course_shift = float(rng.uniform(-0.8, 0.8))
    fences = []
    for k in range(n_f):
        if x > 20.0:
            break
        color = "Blue" if rng.uniform() < 0.5 else "Red"
        rgb = srgb_to_lin((BLUES if color == "Blue" else REDS)[int(rng.integers(0, 8))])
        shade = rng.uniform(0.75, 1.1)
        rgb = tuple(np.clip(np.array(rgb) * shade, 0, 1))
        glossy = rng.uniform() < 0.4
        pm = material(f"Fence{k}", rgb, rough=0.12 if glossy else rng.uniform(0.5, 0.8),
                      spec=0.6 if glossy else 0.4, coat=0.5 if glossy and rng.uniform() < 0.5
                      else 0.0)
        yc = side * 1.5 + course_shift + float(rng.uniform(-0.3, 0.3))
        xc = x
        yaw = math.radians(rng.uniform(-8, 8))
        n = np.array([-math.cos(yaw), -math.sin(yaw), 0.0])  # facing uphill, toward the camera
        a_left = np.cross(n, [0.0, 0.0, 1.0])  # panel's left as seen from the front
        ground = float(terr.height(xc, yc))
        zb = ground + FENCE_LIFT
        c0 = np.array([xc, yc, zb])
        corners = [c0 + a_left * FENCE_W / 2, c0 - a_left * FENCE_W / 2,
                   c0 - a_left * FENCE_W / 2 + [0, 0, FENCE_H],
                   c0 + a_left * FENCE_W / 2 + [0, 0, FENCE_H]]  # BL, BR, TR, TL from the front
        panel = mesh_obj(f"Panel{k}", corners, [(0, 1, 2, 3)], pm)
        # the poles: just outside the panel's sides, a little into the snow
        pole_mat = pm if rng.uniform() < 0.35 else material(
            f"Pole{k}", (0.55, 0.56, 0.58) if rng.uniform() < 0.5 else (0.1, 0.1, 0.1),
            rough=0.3)
        poles = []
        for sgn in (1, -1):
            pc = c0 + sgn * a_left * (FENCE_W / 2 + POLE_R + 0.004)
            g = float(terr.height(pc[0], pc[1]))
            poles.append(cylinder(f"Pole{k}{sgn}", (pc[0], pc[1], g - 0.15), POLE_LEN + 0.15,
                                  POLE_R, pole_mat, n=8))
        fences.append(dict(color=color, centre=c0 + [0, 0, FENCE_H / 2], corners=corners,
                           n=n, a_left=a_left, panel=panel, poles=poles))
        x += float(rng.uniform(2.5, 5.0))
        side = -side

    # ---------------- distractors ----------------
    def spot(near=2.2, ymax=8.0, xr=(2.5, 30.0)):
        # somewhere not right on a fence
        for _ in range(30):
            px, py = float(rng.uniform(*xr)), float(rng.uniform(-ymax, ymax))
            if all(math.hypot(px - fe["centre"][0], py - fe["centre"][1]) > near
                   for fe in fences):
                return px, py
        return px, py

    distract_cols = {
        "dark_blue": srgb_to_lin((20, 30, 80)), "navy": srgb_to_lin((15, 20, 50)),
        "blue": srgb_to_lin((30, 70, 150)), "red": srgb_to_lin((170, 25, 30)),
        "orange": srgb_to_lin((240, 110, 20)), "dark_red": srgb_to_lin((90, 15, 20)),
    }
    names = list(distract_cols)
    kinds = ["box", "post", "jacket", "net", "box", "post", "jacket"]
    n_d = int(rng.integers(2, 6))
    for k in range(n_d):
        kind = kinds[int(rng.integers(0, len(kinds)))]
        cname = names[int(rng.integers(0, len(names)))]
        dm = material(f"D{k}", tuple(distract_cols[cname]), rough=float(rng.uniform(0.3, 0.8)))
        px, py = spot()
        g = float(terr.height(px, py))
        if kind == "box":
            s = rng.uniform(0.3, 0.8, 3)
            box(f"Box{k}", (px, py, g + s[2] / 2 - 0.02), s, dm, yaw=rng.uniform(0, math.pi))
        elif kind == "post":
            cylinder(f"Post{k}", (px, py, g - 0.1), float(rng.uniform(0.8, 1.8)),
                     float(rng.uniform(0.02, 0.05)), dm)
        elif kind == "jacket":
            # a person: dark legs, a jacket-coloured torso (capsule-ish), a head
            legs = material(f"Legs{k}", (0.03, 0.03, 0.04), rough=0.7)
            cylinder(f"Legs{k}", (px, py, g - 0.05), 0.85, 0.13, legs)
            cylinder(f"Jacket{k}", (px, py, g + 0.8), 0.6, 0.19, dm, top_radius=0.16)
            cylinder(f"Head{k}", (px, py, g + 1.4), 0.25, 0.1, legs, top_radius=0.08)
        else:  # a net: a grid of thin strands between two posts
            bpy.ops.mesh.primitive_grid_add(x_subdivisions=14, y_subdivisions=5, size=1.0)
            net = bpy.context.active_object
            length = float(rng.uniform(1.5, 4.0))
            net.scale = (length, 1.0, 1.0)
            net.rotation_euler = (math.radians(90), 0, float(rng.uniform(-0.6, 0.6)) +
                                  math.pi / 2 * (rng.uniform() < 0.3))
            net.location = (px, py, g + 0.55)
            mod = net.modifiers.new("wire", "WIREFRAME")
            mod.thickness = 0.015
            net.data.materials.append(dm)
    n_t = int(rng.integers(2, 9))
    tree_mat = material("Tree", srgb_to_lin((25, 70, 35)), rough=0.8)
    trunk_mat = material("Trunk", srgb_to_lin((70, 45, 25)), rough=0.9)
    for k in range(n_t):
        px, py = spot(near=3.0, ymax=25.0, xr=(4.0, 60.0))
        if abs(py) < 3.5:
            py = math.copysign(3.5 + rng.uniform(0, 4), py)
        g = float(terr.height(px, py))
        h = float(rng.uniform(2.0, 6.0))
        cylinder(f"Trunk{k}", (px, py, g - 0.1), h * 0.25, h * 0.04, trunk_mat, n=8)
        cylinder(f"Tree{k}", (px, py, g + h * 0.2), h * 0.8, h * 0.22, tree_mat, n=12,
                 top_radius=0.0)

    # ---------------- ground truth ----------------
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()

    def px_of(p):
        v = world_to_camera_view(scene, co, Vector(tuple(map(float, p))))
        return [float(v.x) * W, (1.0 - float(v.y)) * H], float(v.z)

    cam_v = Vector(tuple(cam_pos))
    truth_fences = []
    for fe in fences:
        c = fe["centre"]
        d = c - cam_pos
        bearing = math.degrees(math.atan2(float(d @ left_h), float(d @ fh)))
        dist = math.hypot(d[0], d[1])
        cpx, _ = px_of(c)
        cps = [px_of(p) for p in fe["corners"]]
        in_view = all(z > 0 and 0.0 <= q[0] <= W and 0.0 <= q[1] <= H for q, z in cps)
        occluded = False
        c0 = fe["corners"][0]
        for s in (0.1, 0.5, 0.9):
            for t in (0.1, 0.5, 0.9):
                p = c0 - fe["a_left"] * FENCE_W * s + np.array([0, 0, FENCE_H * t])
                dv = p - cam_pos
                L = float(np.linalg.norm(dv))
                hit, loc, nrm, _, ob, _ = scene.ray_cast(dg, cam_v, Vector(tuple(dv / L)),
                                                         distance=L - 0.01)
                if hit and ob is not None and ob.name != fe["panel"].name:
                    occluded = True
        truth_fences.append(dict(color=fe["color"], bearing_deg=bearing, distance_m=dist,
                                 in_view=bool(in_view), occluded=bool(occluded),
                                 centre_px=cpx, corners_px=[q for q, _ in cps]))

    name = f"frame_{i:04d}.jpg"
    scene.render.filepath = os.path.join(out_dir, name)
    t0 = time.time()
    bpy.ops.render.render(write_still=True)
    dt = time.time() - t0
    return dict(image=name, light=light,
                camera=dict(width=W, height=H, fov_deg=FOV_DEG, pitch_deg=pitch_deg,
                            roll_deg=roll_deg),
                fences=truth_fences), dt


def renderer_name(samples):
    import bpy
    return (f"Blender {bpy.app.version_string} (bpy), Cycles on CPU, {samples} samples, "
            f"OpenImageDenoise; tools/vision_set/render_set.py")


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--quality", type=int, default=90)
    ap.add_argument("--jobs", type=int, default=1, help="parallel Blender processes")
    ap.add_argument("--only", default=None, help=argparse.SUPPRESS)  # "k/J": worker k of J
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)

    if a.jobs > 1 and a.only is None:
        procs = [subprocess.Popen([sys.executable, os.path.abspath(__file__), "--out", a.out,
                                   "--frames", str(a.frames), "--seed", str(a.seed),
                                   "--samples", str(a.samples), "--quality", str(a.quality),
                                   "--only", f"{k}/{a.jobs}"]) for k in range(a.jobs)]
        if any(p.wait() != 0 for p in procs):
            sys.exit("a worker failed")
        frames = []
        for k in range(a.jobs):
            part = os.path.join(a.out, f".part{k}.json")
            frames += json.load(open(part))
            os.remove(part)
        frames.sort(key=lambda fr: fr["image"])
    else:
        k, J = (0, 1) if a.only is None else map(int, a.only.split("/"))
        frames = []
        for i in range(k, a.frames, J):
            fr, dt = build_frame(i, a.seed, a.out, a.samples, a.quality)
            frames.append(fr)
            print(f"frame {i}: {fr['light']}, {len(fr['fences'])} fences, render {dt:.1f} s",
                  flush=True)
        if a.only is not None:
            json.dump(frames, open(os.path.join(a.out, f".part{k}.json"), "w"))
            return
    truth = {"format": "skibot-vision-set/1", "renderer": renderer_name(a.samples),
             "frames": frames}
    with open(os.path.join(a.out, "truth.json"), "w") as fh:
        json.dump(truth, fh, indent=1)
    print(f"{len(frames)} frames and truth.json written to {a.out}")


if __name__ == "__main__":
    main()
