# No attention (ablation "w/o temporal attention"): the mean of the valid memory slots; the
# observation is used as is. No parameters.
name: average
