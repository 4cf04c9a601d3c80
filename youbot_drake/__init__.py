"""youbot-drake: the youBot house mission as a Drake systems diagram."""
