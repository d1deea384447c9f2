"""Trust: the fleet's CA and key files (:mod:`.pki`, :mod:`.files`, ``fleet keys``:
:mod:`.cli`) and the zenoh mutual TLS and access control of every fleet session (:mod:`.zsec`)."""
