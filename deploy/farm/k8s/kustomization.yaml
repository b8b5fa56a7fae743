# Kiln's build farm on Kubernetes: NATS, the daemon and the workers.
#
#     (umask 077; head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' > deploy/farm/k8s/token)
#     kubectl apply -k deploy/farm/k8s
#     kubectl cp demo kiln-0:/project/demo    # the project; the daemon bakes it on the farm
#
# Settings are documented in deploy/README.md, "The farm", and beside each in the files.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

# namespace: kiln        # everything into one namespace (create it first)

resources:
  - nats.yaml            # NATS JetStream (or the official chart: see the file's top)
  - daemon.yaml          # the daemon: project and cache claims, Service `kiln`, StatefulSet
  - workers.yaml         # the workers' Deployment
  # secret.example.yaml is not listed on purpose: see the generator below.

# The daemon's bearer token, from the file `token` here (git ignores it). `kubectl apply -k`
# fails while it is missing, so a farm never starts with a placeholder token. The generated
# name carries a hash of the content, and kustomize rewrites the references in daemon.yaml
# and workers.yaml to it, so changing the token rolls the pods onto the new one.
secretGenerator:
  - name: kiln-token
    files:
      - token
    options:
      labels:
        app.kubernetes.io/name: kiln

# Where the cluster pulls the image from (built with `docker build -f deploy/Containerfile
# -t kiln .` and pushed there): replaces `image: kiln` in daemon.yaml and workers.yaml.
images:
  - name: kiln
    newName: registry.example.com/kiln
    newTag: latest

labels:
  - pairs:
      app.kubernetes.io/part-of: kiln-farm
