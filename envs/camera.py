"""The cameras of LaelapsEnv.render(), and where a point of the world lands in their image.

Two cameras follow the trunk:
    | name  | looks from                                    | shows                        |
    | side  | the robot's right, 2.6 m away, level with it  | the ramp's profile, the trot |
    | chase | behind and above, 60° azimuth, 20° down       | the heading, the drift       |

TinyRenderer (PyBullet's software renderer) draws the image: no display, no GPU, the same
on every machine. Rendering reads the physics state and never changes it.
"""
import numpy as np
import pybullet as p

CAMERAS = ("side", "chase")
FOV = 50.0                  # vertical field of view, degrees
NEAR, FAR = 0.05, 20.0      # clipping planes, m
SIDE_DISTANCE, SIDE_HEIGHT = 2.6, 0.25   # m from the trunk, and above it
# Each leg's colour where the centres are drawn (the video's overlay, the GUI's points):
# LF red, RF blue, LH orange, RH green, 0-255.
LEG_COLOURS = ((214, 39, 40), (31, 119, 180), (255, 127, 14), (44, 160, 44))


def matrices(camera, target, size, client):
    """(view, projection) of `camera` aimed at `target` (world, m), for an image of `size`
    (width, height) pixels: PyBullet's column-major 16-tuples."""
    width, height = size
    if camera == "side":
        eye = np.asarray(target) + (0.0, -SIDE_DISTANCE, SIDE_HEIGHT)
        view = p.computeViewMatrix(eye.tolist(), list(target), [0, 0, 1], physicsClientId=client)
    else:
        view = p.computeViewMatrixFromYawPitchRoll(list(target), 2.0, 60.0, -20.0, 0.0, 2,
                                                   physicsClientId=client)
    proj = p.computeProjectionMatrixFOV(FOV, width / height, NEAR, FAR, physicsClientId=client)
    return view, proj


def image(camera, target, size, client):
    """The RGB image (height, width, 3), uint8, and the (view, projection) it was taken with."""
    view, proj = matrices(camera, target, size, client)
    width, height = size
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                        physicsClientId=client)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3], (view, proj)


def project(points, view, proj, size):
    """Pixel coordinates (column, row) of world points (n, 3) in the image of (view, proj).

    OpenGL's pipeline: clip = P V [x, 1]; normalised device coordinates clip / w in
    [-1, 1]; the row counts down from the top of the image.
    """
    width, height = size
    v = np.asarray(view).reshape(4, 4).T          # PyBullet's matrices are column-major
    pr = np.asarray(proj).reshape(4, 4).T
    homogeneous = np.c_[np.asarray(points, float), np.ones(len(points))]
    clip = homogeneous @ (pr @ v).T
    ndc = clip[:, :2] / clip[:, 3:4]
    return np.c_[(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height]
