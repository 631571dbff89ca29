"""Stage 1, the environments: the paper's three domains (registry, observation and action
sizes, learner inputs, pretraining-state samplers, run defaults), MiniGrid's grid as a flat
vector, and evaluation episodes advanced together (CartPole's and DoorKey's in NumPy). Reading a domain
fact imports no environment library and no teacher."""
