# The shape of the daemon's bearer token Secret, for those who manage Secrets themselves
# (sealed-secrets, an external secrets operator, `kubectl apply` from a vault). It is NOT in
# kustomization.yaml: there, the Secret is generated from the file `token` beside it, so no
# placeholder token can ever be deployed. To use this file instead, remove the
# secretGenerator from kustomization.yaml, put a real token below and apply it yourself:
#
#     kubectl apply -f my-secret.yaml   # a copy of this file with the real token
#
# The daemon (`kiln serve --token-file`) requires the token on PUT, POST and DELETE; workers
# (`kiln worker --token-file`) send it with their PUTs to the CAS. Both mount this Secret at
# /etc/kiln/token, so the token is the file /etc/kiln/token/token. A long random string, e.g.
#     head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n'
apiVersion: v1
kind: Secret
metadata:
  name: kiln-token
  labels:
    app.kubernetes.io/name: kiln
type: Opaque
stringData:
  token: REPLACE-WITH-A-LONG-RANDOM-TOKEN
---
# Only for a NATS server with accounts: the credentials file (JWT and nkey seed, from
# `nsc generate creds`) that the daemon and workers pass as --nats-creds (uncomment the
# nats-creds volume in daemon.yaml and workers.yaml). Its user needs JetStream in its account;
# see deploy/README.md, "NATS credentials", for the subjects it must be allowed.
apiVersion: v1
kind: Secret
metadata:
  name: kiln-nats-creds
  labels:
    app.kubernetes.io/name: kiln
type: Opaque
stringData:
  kiln.creds: |
    -----BEGIN NATS USER JWT-----
    REPLACE-WITH-THE-USER-JWT
    ------END NATS USER JWT------
    -----BEGIN USER NKEY SEED-----
    REPLACE-WITH-THE-NKEY-SEED
    ------END USER NKEY SEED------
