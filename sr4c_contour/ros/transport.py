"""
Keep the readers off the lockstep critical path out of Fast DDS's shared-memory transport.

A recorder killed with SIGKILL could stop the control loop (issue 25, item 1). On one machine
Fast DDS delivers to a reader through a shared-memory *port* of the reader's process (a ring of
descriptors guarded by an interprocess mutex in ``/dev/shm``). A process that dies while its
listener thread holds that mutex leaves it locked: every writer that sends to the dead reader
then blocks in ``SharedMemManager::Port::try_push`` on the mutex (seen with gdb on the
controller's main thread while robot_sim waited for its command: ``interprocess_mutex::lock``
under ``SharedMemTransport::push_discard``, under ``rcl_publish``; robot_sim's own thread was
waiting for the writer mutex its event thread held, in the same call), until the dead
participant's lease expires (Fast DDS's default 20 s; a /clock gap of 22.7 s was measured).
robot_sim's command timeout (1 s) then put the arm in the safe state. The listener holds the
mutex only while it takes what arrived, so a SIGKILL hits that window now and then, not every
time: of 27 recorders killed mid-run before this change, 2 runs ended in the safe state and a
third stalled for 2 s.

A reader reached over UDP has no such port: its writers send datagrams to a loopback port, and
the kernel drops what a dead or stopped process does not take (measured: a stopped reader's
socket queue fills, the writer goes on). With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
rmw_fastrtps (Jazzy) adds the shared-memory transport to every participant itself, so
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` does not remove it (measured: the ``dds.shm.<port>``
listener threads stay). What does is a default participant profile whose default unicast
locator is UDPv4 on 127.0.0.1: the participant then opens no shared-memory port and announces
UDP alone for its endpoints, whatever transports exist. :func:`use_udp_only` writes that
profile (:data:`PROFILE_XML`) once per machine and points ``FASTRTPS_DEFAULT_PROFILES_FILE``
at it, before ``rclpy.init``: the recorder and the marker node call it. A user's own profile
file (the variable already set) is kept; other RMW implementations ignore it.
"""

import hashlib
import os
import pathlib
import tempfile
from typing import MutableMapping, Optional

PROFILES_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
PROFILES_ENV_NEW = 'FASTDDS_DEFAULT_PROFILES_FILE'
PROFILE_NAME = 'sr4c_contour_udp_reader'
PROFILE_XML = f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- sr4c_contour: a participant off the lockstep critical path (recorder, viewers). Its
     endpoints are reached by UDP on the loopback interface only, never through a shared-memory
     port that a killed process could leave locked (sr4c_contour/ros/transport.py). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="{PROFILE_NAME}" is_default_profile="true">
    <rtps>
      <defaultUnicastLocatorList>
        <locator>
          <udpv4>
            <address>127.0.0.1</address>
          </udpv4>
        </locator>
      </defaultUnicastLocatorList>
    </rtps>
  </participant>
</profiles>
"""


def profile_path(directory: Optional[pathlib.Path] = None) -> pathlib.Path:
    """
    Return the file that holds :data:`PROFILE_XML`, written if it is not there yet.

    :param directory: where to keep it; None for the system's temporary directory.
    :return: the path (its name carries the digest of the text, so no stale copy is used).
    """
    directory = pathlib.Path(tempfile.gettempdir()) if directory is None else directory
    digest = hashlib.sha256(PROFILE_XML.encode()).hexdigest()[:12]
    path = directory / f'{PROFILE_NAME}_{digest}.xml'
    if not path.is_file():
        partial = path.with_suffix(f'.{os.getpid()}.tmp')
        partial.write_text(PROFILE_XML)
        os.replace(partial, path)  # atomic: a process starting beside this one reads all of it
    return path


def use_udp_only(environ: Optional[MutableMapping[str, str]] = None,
                 directory: Optional[pathlib.Path] = None) -> Optional[str]:
    """
    Make this process's DDS participant reachable by UDP only, unless the user gave profiles.

    Call it before ``rclpy.init``, i.e. before ``run_node``.

    :param environ: the environment to change; None for ``os.environ``.
    :param directory: where the profile file goes (:func:`profile_path`).
    :return: the profile file now in use, or None when the user's own profile file is kept.
    """
    environ = os.environ if environ is None else environ
    if environ.get(PROFILES_ENV) or environ.get(PROFILES_ENV_NEW):
        return None
    path = str(profile_path(directory))
    environ[PROFILES_ENV] = path
    return path


def transport_note(environ: Optional[MutableMapping[str, str]] = None) -> str:
    """
    Describe how this process's participant is reached, for a start-up line.

    :param environ: the environment; None for ``os.environ``.
    :return: the text.
    """
    environ = os.environ if environ is None else environ
    profiles = environ.get(PROFILES_ENV) or environ.get(PROFILES_ENV_NEW) or ''
    if pathlib.Path(profiles).name.startswith(PROFILE_NAME):
        return ('DDS: reached by UDP on 127.0.0.1 only, no shared-memory port (a killed '
                'reader cannot block its writers)')
    if profiles:
        return f'DDS: the participant profile of {profiles}'
    return 'DDS: the default transports (shared memory and UDP)'
