# Ray cluster launcher config for the candere grids (`ray up cluster.yaml`).
#
#   ray up cluster.yaml                      # start the head (and workers on demand)
#   ray dashboard cluster.yaml               # port-forward the dashboard to localhost:8265
#   RAY_ADDRESS=http://127.0.0.1:8265 ray job submit --working-dir . -- \
#       python -m candere.tune paper_figures --preset paper --address auto --storage s3://BUCKET/candere
#   ray down cluster.yaml
#
# Results must go to storage every node can write (s3://, gs://, or a shared NFS path):
# trials checkpoint from the worker nodes. Rerunning the same job resumes the experiment.
# See docs/orchestration.md.

cluster_name: candere

max_workers: 20
upscaling_speed: 1.0
idle_timeout_minutes: 10

provider:
  type: aws
  region: us-west-2
  availability_zone: us-west-2a,us-west-2b
  cache_stopped_nodes: false
  # The security group Ray creates opens only SSH to the outside; the dashboard (8265)
  # and GCS (6379) stay reachable from inside the cluster only (see head_start_ray_commands).

auth:
  ssh_user: ubuntu

available_node_types:
  head:
    # The head runs the Tune driver only (num-cpus 0 below keeps trials off it).
    resources: {"CPU": 0}
    node_config:
      InstanceType: m7i.large
      ImageId: ami-0c2b0d3fb02824d92   # Ubuntu 22.04 (us-west-2); pick a current one
      BlockDeviceMappings:
        - DeviceName: /dev/sda1
          Ebs: {VolumeSize: 100}
  cpu_worker:
    # One trial per CPU (one torch thread each). A c7i.8xlarge has 32 vCPUs.
    min_workers: 0
    max_workers: 20
    resources: {"CPU": 32}
    node_config:
      InstanceType: c7i.8xlarge
      ImageId: ami-0c2b0d3fb02824d92
      InstanceMarketOptions:
        MarketType: spot               # trials resume from checkpoints after a preemption
head_node_type: head

# On-premises machines instead of AWS: replace `provider` and `available_node_types`
# with the block below (and set auth.ssh_user / ssh_private_key for your machines).
#
# provider:
#   type: local
#   head_ip: 10.0.0.10
#   worker_ips: [10.0.0.11, 10.0.0.12]
# auth:
#   ssh_user: candere
#   ssh_private_key: ~/.ssh/id_ed25519
# available_node_types:
#   local.cluster.node:
#     resources: {}
#     node_config: {}
#     max_workers: 2
# head_node_type: local.cluster.node

file_mounts:
  # The package source; `ray job submit --working-dir .` ships the same tree per job.
  /home/ubuntu/candere: .

setup_commands:
  # Python venv; torch is installed first so the cluster chooses its own build (an image's
  # torch is kept), and the package's range accepts it.
  - python3 -m venv --system-site-packages ~/venv || (sudo apt-get update && sudo apt-get install -y python3-venv && python3 -m venv --system-site-packages ~/venv)
  - ~/venv/bin/pip install --upgrade pip
  - ~/venv/bin/python -c "import torch" 2>/dev/null || ~/venv/bin/pip install torch
  - ~/venv/bin/pip install -e "/home/ubuntu/candere[cluster]"
  - grep -q 'venv/bin' ~/.bashrc || echo 'export PATH=$HOME/venv/bin:$PATH' >> ~/.bashrc

head_start_ray_commands:
  - ~/venv/bin/ray stop
  # Dashboard bound to localhost: reach it through `ray dashboard cluster.yaml` (SSH tunnel).
  - ulimit -n 65536; ~/venv/bin/ray start --head --port=6379 --num-cpus=0 --dashboard-host=127.0.0.1 --autoscaling-config=~/ray_bootstrap_config.yaml --disable-usage-stats

worker_start_ray_commands:
  - ~/venv/bin/ray stop
  - ulimit -n 65536; ~/venv/bin/ray start --address=$RAY_HEAD_IP:6379 --disable-usage-stats
