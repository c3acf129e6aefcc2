# SLURM through hydra-submitit-launcher (`pip install -e .[slurm]`): one array task per sweep job,
# results land in the same job directories as with any launcher (shared file system), so resume and
# the config hash work unchanged. Set the partition for your cluster, e.g.
#   python -m museum_lab +experiment=search_memory hydra/launcher=slurm hydra.launcher.partition=compute -m
defaults:
  - submitit_slurm
partition: null            # sbatch --partition (null = the cluster's default)
timeout_min: 120           # sbatch --time, minutes per job (a paper-scale job takes seconds to minutes)
cpus_per_task: 1           # the kernel is single-threaded; one job = one core
mem_gb: 2
array_parallelism: 64      # at most this many array tasks at once
submitit_folder: ${hydra.sweep.dir}/.submitit/%j   # sbatch scripts and per-job logs
