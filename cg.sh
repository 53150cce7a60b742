cd /tmp/h2
for f in prof_mesh.py prof_mesh_n.py; do for n in 1 4; do
PYTHONPATH=/tmp/ref:/work/port/src timeout 1200 valgrind --tool=callgrind --callgrind-out-file=/tmp/h2/cg.$f.$n --log-file=/tmp/h2/cg.$f.$n.log /work/main/.venv/bin/python $f $n > /dev/null 2>&1
grep -h "summary\|totals" /tmp/h2/cg.$f.$n | head -1 | sed "s/^/$f $n /"
done; done
