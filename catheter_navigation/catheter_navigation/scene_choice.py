"""The scene a node works in: a scene file and the access it is built for; no rclpy.

Every node that loads a scene (navigator_node, task_node, the scripted
clinician, the demo) takes the same two parameters: ``scene`` (a bundled
name or a path) and ``access`` (one of the accesses the file allows; ''
for its first). The Scene is then in that access's ``catheter_base``.
"""

from catheter_navigation.vessel_map import load_scene


class SceneChoiceError(ValueError):
    """A scene file or an access that cannot be used; ``field`` is the parameter to blame."""

    def __init__(self, field, message):
        super().__init__(message)
        self.field = field


def load_scene_for(scene, access=''):
    """The Scene of the file ``scene`` for ``access`` ('' or None: the file's first).

    Raises SceneChoiceError: ``field`` 'scene' for a bad file, 'access' for an
    access the file does not allow (the message lists those it does).
    """
    try:
        default = load_scene(scene)
    except ValueError as exc:
        raise SceneChoiceError('scene', str(exc)) from None
    if not access or access == default.access:
        return default
    allowed = [a.name for a in default.accesses]
    if access not in allowed:
        raise SceneChoiceError('access', f'{access!r} is not an access the scene {default.name} allows '
                                         f'({allowed or "none"})')
    try:
        return load_scene(scene, access)
    except ValueError as exc:
        raise SceneChoiceError('scene', str(exc)) from None


# the physics names the access vessel's wall above its targets so when the catheter comes down it from above
ACCESS_WALL_SUFFIX = '_access'


def access_wall_name(scene):
    """The wall whose contacts the shaft makes whatever the tip does (a force limit leaves them out): from
    the groin the access branch's (``scene.access``), from above ``<vessel>_access`` (the physics' name for
    the access vessel's wall above its targets); '' without an access."""
    if not scene.access:
        return ''
    return scene.access + ACCESS_WALL_SUFFIX if scene.access_from_above else scene.access
