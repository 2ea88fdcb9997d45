"""Who may do what on the console session: Zenoh access control built from the operators' identities.

The GCS listens for consoles on its own Zenoh session with
``default_permission: deny`` and allows only

- anyone who got in: subscribing to the mission's keys, receiving its
  samples, asking ``info``, receiving replies;
- the operators (by Zenoh user name and/or TLS certificate common name):
  asking ``command``.

Zenoh drops any other message at the GCS's door, so a console that is not an
operator's never reaches the command queryable. Who gets in at all is the
authentication's job (a credentials file, or mutual TLS).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from gcs.remote.keys import ConsoleKeys


def console_access_control(keys: ConsoleKeys, usernames: Sequence[str] = (), cert_common_names: Sequence[str] = ()) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for one mission's console session."""
    everything = [f"{keys.root}/**"]
    rules: list[dict[str, Any]] = [
        {
            "id": "watch-out",
            "permission": "allow",
            "flows": ["egress"],
            "messages": ["put", "declare_queryable", "reply"],
            "key_exprs": everything,
        },
        {"id": "watch-in", "permission": "allow", "flows": ["ingress"], "messages": ["declare_subscriber"], "key_exprs": everything},
        {"id": "info", "permission": "allow", "flows": ["ingress"], "messages": ["query"], "key_exprs": [keys.info, keys.discovery]},
    ]
    subjects: list[dict[str, Any]] = [{"id": "anyone"}]
    policies: list[dict[str, Any]] = [{"rules": ["watch-out", "watch-in", "info"], "subjects": ["anyone"]}]
    operators = []
    if usernames:
        subjects.append({"id": "operator-users", "usernames": list(usernames)})
        operators.append("operator-users")
    if cert_common_names:
        subjects.append({"id": "operator-certs", "cert_common_names": list(cert_common_names)})
        operators.append("operator-certs")
    if operators:
        rules.append({"id": "command", "permission": "allow", "flows": ["ingress"], "messages": ["query"], "key_exprs": [keys.command]})
        policies.append({"rules": ["command"], "subjects": operators})
    else:  # read-only: commands still reach the GCS, which refuses each one with an event
        policies[0]["rules"].append("command-refused")
        rules.append(
            {"id": "command-refused", "permission": "allow", "flows": ["ingress"], "messages": ["query"], "key_exprs": [keys.command]}
        )
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}
