import glob, json
import ajar, cv2  # PYTHONPATH=build/python (or `cmake --install`); images are BGR numpy arrays

rig = ajar.load_rig("datasets/samples/mixed/rig.yaml")
perception = ajar.DoorPerception(rig, mode="features")  # the same chain and models as the C++ above
for left in sorted(glob.glob("datasets/samples/mixed/frames/0000??.png")):
    depth = cv2.imread(left.replace(".png", "_depth.png"), cv2.IMREAD_UNCHANGED)  # uint16 mm
    line = perception.process(cv2.imread(left), depth=depth, image=left)  # a dict: one ajar/1 line
    for obj in line["objects"]:
        if obj["status"] == "measured":
            print(json.dumps({"image": left, "task_frame": obj["task_frame"]["position"]}))
