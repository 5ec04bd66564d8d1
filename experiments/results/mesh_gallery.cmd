python experiments/mesh_gallery.py 
