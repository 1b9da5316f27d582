"""Errors raised by the MAVLink bridge.

::

    BridgeError                   anything the bridge could not do; the CLI exits 1 with its message
     +-- LinkError                the connection URL or device is unusable
     +-- TransferTimeout          the vehicle stopped answering during a transfer
     +-- UploadError              an upload failed (says whether the old mission may be damaged)
     +-- DownloadError            a download failed
     +-- VerifyMismatch           the mission read back differs from the one sent
     +-- RemoteProtocolError      the vehicle broke the protocol
     +-- MissionFileError         a mission file is malformed
"""

from __future__ import annotations


class BridgeError(Exception):
    """Base class of every error the bridge raises."""
